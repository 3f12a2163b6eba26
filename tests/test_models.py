"""Networks at the tiny preset (one shape check at the paper's): shapes, masks, gradients,
determinism, batched == per-sample, payload round trip and the summary command (ModelConfig
itself: test_config.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from danceanyway.checkpoint import load_checkpoint, save_checkpoint
from danceanyway.config import ModelConfig
from danceanyway.errors import CheckpointError, ConfigError
from danceanyway.models import (NETWORKS, DanceAnyWayModel, bone_adjacency, example_inputs, forward_flops,
                                model_summary, part_adjacency, scatter_beat_poses, sinusoidal_encoding)
from danceanyway.models.model import build_networks, network_call
from danceanyway.skeleton import BODY_PARTS, JOINT_INDEX

TINY = ModelConfig.preset("tiny")
T, TS = TINY.clip_frames, TINY.seed_frames


def bone(name: str) -> int:
    return JOINT_INDEX[name] - 1


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    # Toy-sized ops on a shared 2-core machine: a second intra-op thread only adds contention.
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def nets() -> dict[str, torch.nn.Module]:
    torch.manual_seed(0)
    return {k: v.eval() for k, v in build_networks(TINY).items()}


@pytest.fixture()
def batch() -> dict[str, torch.Tensor]:
    return example_inputs(TINY, batch=3, generator=torch.Generator().manual_seed(1))


def bps_call(net, x, **over):
    args = dict(mfcc=x["mfcc"], chroma=x["chroma"], beat_frames=x["beat_frames"], beat_mask=x["beat_mask"],
                seed_beat_mask=x["seed_beat_mask"], beat_bones=x["beat_bones"])
    args.update(over)
    return net(**args)


def rps_call(net, x, noise=None, **over):
    if noise is None and "generator" not in over:
        noise = torch.randn(x["mfcc"].shape[0], x["mfcc"].shape[1], TINY.rps_noise_dim,
                            generator=torch.Generator().manual_seed(5))
    args = dict(mfcc=x["mfcc"], chroma=x["chroma"], seed_bones=x["bones"][:, :TS], beat_bones=x["beat_bones"],
                beat_frames=x["beat_frames"], beat_mask=x["beat_mask"], noise=noise)
    args.update(over)
    return net(**args)


# ------------------------------------------------------------------------------- pieces


def test_bone_graph_from_parents():
    adj = bone_adjacency()
    assert adj.shape == (23, 23) and (adj == adj.T).all() and not adj.diagonal().any()
    # share the pelvis / the left hip / the left knee
    assert adj[bone("left_hip"), bone("spine1")] and adj[bone("left_hip"), bone("right_hip")]
    assert adj[bone("left_hip"), bone("left_knee")] and adj[bone("left_knee"), bone("left_ankle")]
    assert not adj[bone("left_hip"), bone("left_ankle")]
    # spine3 joint is shared by the spine3, neck and both collar bones: a 4-clique
    hub = [bone(n) for n in ("spine3", "neck", "left_collar", "right_collar")]
    assert adj[np.ix_(hub, hub)].sum() == 12
    # sum over joints of C(bones touching the joint, 2): pelvis 3, spine3 6, 17 joints with 2 bones
    assert adj.sum() == 2 * (3 + 6 + 17)
    parts = part_adjacency()
    names = list(BODY_PARTS)
    torso = names.index("torso")
    assert parts[torso].sum() == len(names) - 1
    assert parts[names.index("left_leg")].sum() == 1


def test_sinusoidal_encoding_matches_formula_at_irregular_positions():
    pos = torch.tensor([[0, 3, 17]])
    enc = sinusoidal_encoding(pos, 6)
    assert torch.allclose(enc[0, 0], torch.tensor([0.0, 1.0, 0.0, 1.0, 0.0, 1.0]))
    freq = torch.exp(-math.log(10000.0) * torch.arange(3) / 3)
    expected = torch.stack([(17 * freq).sin(), (17 * freq).cos()], -1).flatten()
    assert torch.allclose(enc[0, 2], expected, atol=1e-6)
    assert sinusoidal_encoding(pos, 5).shape == (1, 3, 5)


def test_scatter_places_seed_and_valid_beats_only():
    seed = torch.full((1, 4, 23, 3), 1.0)
    beats = torch.stack([torch.full((23, 3), float(v)) for v in (2, 3, 4, 5)])[None]
    frames = torch.tensor([[2, 6, 8, 9]])
    mask = torch.tensor([[True, True, False, True]])
    poses, known = scatter_beat_poses(seed_bones=seed, beat_bones=beats, beat_frames=frames,
                                      beat_mask=mask, frames=10)
    assert known.tolist() == [[True] * 4 + [False, False, True, False, False, True]]
    assert poses[0, :4].eq(1.0).all()  # the beat inside the seed does not override it
    assert poses[0, 6].eq(3.0).all() and poses[0, 9].eq(5.0).all()
    assert poses[0, [4, 5, 7, 8]].eq(0.0).all()  # the masked slot (frame 8) stays empty


# ------------------------------------------------------------------------------- shapes


def test_shapes_and_unit_norms_tiny(nets, batch):
    b = batch["mfcc"].shape[0]
    out = bps_call(nets["bps"], batch)
    assert out.shape == (b, TINY.max_beats, 23, 3)
    assert torch.allclose(out.norm(dim=-1), torch.ones(()), atol=1e-5)
    bones, z = rps_call(nets["rps"], batch)
    assert bones.shape == (b, T, 23, 3) and z.shape == (b, T, TINY.d_z)
    assert torch.allclose(bones.norm(dim=-1), torch.ones(()), atol=1e-5)
    assert nets["disc"](batch["bones"]).shape == (b,)
    traj = nets["traj"]
    assert traj(bones=batch["bones"], root=batch["root"]).shape == (b, T, 3)
    assert traj.generate(bones=batch["bones"], seed_root=batch["root"][:, :TS]).shape == (b, T, 3)


def test_shapes_paper_preset():
    cfg = ModelConfig.preset("paper")
    x = example_inputs(cfg, batch=1, frames=30, generator=torch.Generator().manual_seed(0))
    shapes = {"bps": (1, 20, 23, 3), "rps": (1, 30, 23, 3), "disc": (1,),
              "traj": (1, 30, 3)}
    torch.manual_seed(0)
    for name, net in build_networks(cfg).items():
        out = network_call(name, net.eval(), x, seed_frames=10)
        first = out[0] if isinstance(out, tuple) else out
        assert first.shape == shapes[name], name
        assert torch.isfinite(first).all()


def test_longer_windows_up_to_max_frames(nets):
    x = example_inputs(TINY, batch=1, frames=150, generator=torch.Generator().manual_seed(2))
    bones, _ = rps_call(nets["rps"], x)
    assert bones.shape == (1, 150, 23, 3)
    too_long = example_inputs(TINY, batch=1, frames=TINY.max_frames + 1)
    with pytest.raises(ValueError, match="513 frames; the model accepts 1..512"):
        rps_call(nets["rps"], too_long)


# ------------------------------------------------------------------------------- masks


def test_bps_reads_only_seed_slots_and_ignores_padding(nets, batch):
    net = nets["bps"]
    base = bps_call(net, batch)
    seed = batch["seed_beat_mask"]
    # seed slots return the given seed poses
    assert torch.allclose(base[seed], batch["beat_bones"][seed], atol=1e-6)
    # non-seed beat bones are not read
    other = batch["beat_bones"].clone()
    other[~seed] = torch.randn_like(other[~seed])
    assert torch.equal(bps_call(net, batch, beat_bones=other), base)
    # a padded slot: mask it, then change its frame; the real slots do not move
    last = int(batch["beat_mask"][0].nonzero().max())
    mask = batch["beat_mask"].clone()
    mask[:, last] = False
    masked = bps_call(net, batch, beat_mask=mask)
    frames = batch["beat_frames"].clone()
    frames[:, last] = 1
    moved = bps_call(net, batch, beat_mask=mask, beat_frames=frames)
    assert torch.allclose(moved[mask], masked[mask], atol=1e-6)
    assert not torch.allclose(masked[mask], base[mask], atol=1e-6)  # masking does change attention


def test_bps_without_any_beat_is_finite(nets, batch):
    none = torch.zeros_like(batch["beat_mask"])
    assert torch.isfinite(bps_call(nets["bps"], batch, beat_mask=none, seed_beat_mask=none)).all()


def test_rps_ignores_padded_slots_and_uses_beats(nets, batch):
    net = nets["rps"]
    mask = batch["beat_mask"].clone()
    mask[:, 5:] = False
    base, z = rps_call(net, batch, beat_mask=mask)
    noisy = batch["beat_bones"].clone()
    noisy[:, 5:] = torch.randn_like(noisy[:, 5:])
    frames = batch["beat_frames"].clone()
    frames[:, 5:] = T - 1
    again, z2 = rps_call(net, batch, beat_mask=mask, beat_bones=noisy, beat_frames=frames)
    assert torch.equal(base, again) and torch.equal(z, z2)
    # a real beat pose after the seed changes the output
    changed = batch["beat_bones"].clone()
    changed[:, 4] = torch.randn_like(changed[:, 4])
    assert not torch.allclose(rps_call(net, batch, beat_mask=mask, beat_bones=changed)[0], base)
    # ablation -BPS: no beats at all
    none, _ = rps_call(net, batch, beat_mask=torch.zeros_like(mask))
    assert torch.isfinite(none).all()


# ------------------------------------------------------------------------------- determinism


def test_eval_deterministic_and_noise_from_generator(nets, batch):
    net = nets["rps"]
    a = rps_call(net, batch)[0]
    assert torch.equal(a, rps_call(net, batch)[0])
    g = lambda s: torch.Generator().manual_seed(s)  # noqa: E731
    r1 = rps_call(net, batch, generator=g(3))[0]
    assert torch.equal(r1, rps_call(net, batch, generator=g(3))[0])
    assert not torch.allclose(r1, rps_call(net, batch, generator=g(4))[0])


def test_batched_equals_per_sample(nets, batch):
    b = batch["mfcc"].shape[0]
    batch["beat_mask"][1, 8:] = False  # different padding per sample
    noise = torch.randn(b, T, TINY.rps_noise_dim, generator=torch.Generator().manual_seed(9))
    one = lambda i: {k: v[i:i + 1] for k, v in batch.items()}  # noqa: E731
    full = {
        "bps": bps_call(nets["bps"], batch),
        "rps": rps_call(nets["rps"], batch, noise=noise)[0],
        "disc": nets["disc"](batch["bones"]),
        "traj": nets["traj"](bones=batch["bones"], root=batch["root"]),
        "gen": nets["traj"].generate(bones=batch["bones"], seed_root=batch["root"][:, :TS]),
    }
    for i in range(b):
        x = one(i)
        single = {
            "bps": bps_call(nets["bps"], x),
            "rps": rps_call(nets["rps"], x, noise=noise[i:i + 1])[0],
            "disc": nets["disc"](x["bones"]),
            "traj": nets["traj"](bones=x["bones"], root=x["root"]),
            "gen": nets["traj"].generate(bones=x["bones"], seed_root=x["root"][:, :TS]),
        }
        for k in full:
            assert torch.allclose(full[k][i:i + 1], single[k], atol=1e-5), (k, i)


def test_generate_matches_teacher_forcing_on_its_own_output(nets, batch):
    traj = nets["traj"]
    seed = batch["root"][:, :TS]
    gen = traj.generate(bones=batch["bones"], seed_root=seed)
    assert torch.equal(gen[:, :TS], seed)
    forced = traj(bones=batch["bones"], root=gen)
    # frame t of the forced pass sees gen[:, :t] only: the same inputs as the decoding step
    assert torch.allclose(forced[:, TS:], gen[:, TS:], atol=1e-5)
    # causal: changing the future root does not change earlier predictions
    later = gen.clone()
    later[:, 40:] += 1.0
    assert torch.allclose(traj(bones=batch["bones"], root=later)[:, :41], forced[:, :41], atol=1e-6)


# ------------------------------------------------------------------------------- gradients


def test_gradients_reach_every_parameter(batch):
    torch.manual_seed(0)
    nets = build_networks(TINY.replace(dropout=0.1))
    outs = {
        "bps": bps_call(nets["bps"].train(), batch).sum(),
        "rps": sum(o.square().sum() for o in rps_call(nets["rps"].train(), batch)),
        "disc": nets["disc"].train()(batch["bones"]).sum(),
        "traj": nets["traj"].train()(bones=batch["bones"], root=batch["root"]).square().sum(),
    }
    for name, loss in outs.items():
        loss.backward()
        for pname, p in nets[name].named_parameters():
            assert p.grad is not None, (name, pname)
            assert p.grad.abs().sum() > 0, (name, pname)


# ------------------------------------------------------------------------------- container


def test_payload_round_trip_through_a_file(tmp_path, batch):
    torch.manual_seed(3)
    model = DanceAnyWayModel(TINY).eval()
    path = save_checkpoint(tmp_path / "m.pt", model.model_payload(stages=["bps"]))
    payload = load_checkpoint(path, require=("model_config", "state_dict"))
    assert payload["kind"] == "model" and payload["stages"] == ["bps"]
    assert payload["clip_config"]["clip_frames"] == TINY.clip_frames
    again = DanceAnyWayModel.from_payload(payload).eval()
    assert torch.equal(bps_call(model.bps, batch), bps_call(again.bps, batch))
    assert torch.equal(rps_call(model.rps, batch)[0], rps_call(again.rps, batch)[0])
    assert torch.equal(model.disc(batch["bones"]), again.disc(batch["bones"]))
    seed = batch["root"][:, :TS]
    assert torch.equal(model.traj.generate(bones=batch["bones"], seed_root=seed),
                       again.traj.generate(bones=batch["bones"], seed_root=seed))


def test_from_payload_errors():
    good = DanceAnyWayModel(TINY).model_payload()
    with pytest.raises(CheckpointError, match="lacks \\['state_dict'\\]"):
        DanceAnyWayModel.from_payload({"model_config": good["model_config"]})
    other = {**good, "model_config": ModelConfig.preset("paper").to_dict()}
    with pytest.raises(CheckpointError, match="weights do not match model_config"):
        DanceAnyWayModel.from_payload(other)
    with pytest.raises(ConfigError, match="unknown keys"):
        DanceAnyWayModel.from_payload({**good, "model_config": {**good["model_config"], "x": 1}})
    with pytest.raises(CheckpointError, match="expected a dict, got list"):
        DanceAnyWayModel.from_payload([])


def test_summary_and_flops():
    counts = model_summary(TINY)
    assert list(counts) == list(NETWORKS)
    nets = build_networks(TINY)
    assert counts["bps"] == sum(p.numel() for p in nets["bps"].parameters())
    one, two = forward_flops(TINY, batch=1, frames=30), forward_flops(TINY, batch=2, frames=30)
    for name in NETWORKS:
        assert one[name] > 0 and two[name] == 2 * one[name], name


def test_summary_command_json(capsys):
    from danceanyway.cli import main

    assert main(["summary", "--preset", "tiny", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data == model_summary(TINY)
    assert set(data) == {"bps", "rps", "disc", "traj"}
    assert main(["summary", "--preset", "tiny"]) == 0
    table = capsys.readouterr().out
    assert "rps" in table and "total" in table


# ------------------------------------------------------------------------------- input errors


def test_input_errors_name_the_argument(nets, batch):
    """Tensor contracts between the package's own modules: a broken one is a bug (ValueError,
    the CLI's "internal error"), not a user's error (test_architecture.py checks every raise)."""
    with pytest.raises(ValueError, match="mfcc: expected a \\(b, T, 60\\) tensor, got \\(3, 70, 20\\)"):
        bps_call(nets["bps"], batch, mfcc=batch["mfcc"][..., :20])
    with pytest.raises(ValueError, match="chroma: expected shape \\(3, 70, 12\\)"):
        bps_call(nets["bps"], batch, chroma=batch["chroma"][:, :10])
    frames = batch["beat_frames"].clone()
    frames[0, 4] = T
    with pytest.raises(ValueError, match="valid beats must lie in \\[0, 70\\)"):
        bps_call(nets["bps"], batch, beat_frames=frames)
    with pytest.raises(ValueError, match="beat_frames: expected a \\(3, B\\) integer tensor"):
        bps_call(nets["bps"], batch, beat_frames=batch["beat_frames"].float())
    with pytest.raises(ValueError, match="beat_mask: expected a \\(3, 20\\) bool tensor"):
        bps_call(nets["bps"], batch, beat_mask=batch["beat_mask"].int())
    with pytest.raises(ValueError, match="seed_beat_mask: expected a \\(3, 20\\) bool tensor"):
        bps_call(nets["bps"], batch, seed_beat_mask=batch["seed_beat_mask"][:, :3])
    with pytest.raises(ValueError, match="beat_bones: expected a \\(b, t, 23, 3\\) tensor"):
        bps_call(nets["bps"], batch, beat_bones=batch["beat_bones"][..., :2])
    with pytest.raises(ValueError, match="beat_bones: 19 frames, expected 20"):
        bps_call(nets["bps"], batch, beat_bones=batch["beat_bones"][:, 1:])
    with pytest.raises(ValueError, match="seed_bones: 70 frames, expected 1..69"):
        rps_call(nets["rps"], batch, seed_bones=batch["bones"])
    with pytest.raises(ValueError, match="seed_bones: batch size 1, expected 3"):
        rps_call(nets["rps"], batch, seed_bones=batch["bones"][:1, :TS])
    with pytest.raises(ValueError, match="noise: expected shape \\(3, 70, 4\\)"):
        rps_call(nets["rps"], batch, noise=torch.zeros(3, 70, 5))
    with pytest.raises(ValueError, match="bones: expected a \\(b, t, 23, 3\\) tensor, got \\(3, 70, 69\\)"):
        nets["disc"](batch["bones"].flatten(2))
    with pytest.raises(ValueError, match="root: expected shape \\(3, 70, 3\\)"):
        nets["traj"](bones=batch["bones"], root=batch["root"][:, :5])
    with pytest.raises(ValueError, match="seed_root: expected shape \\(3, T_S, 3\\) with 1 <= T_S <= 70"):
        nets["traj"].generate(bones=batch["bones"], seed_root=batch["root"][:, :0])
    with pytest.raises(ValueError, match="the model accepts at most 512"):
        nets["traj"].generate(bones=torch.ones(1, 513, 23, 3), seed_root=torch.zeros(1, 2, 3))
