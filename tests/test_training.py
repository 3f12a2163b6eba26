"""Training: config, RNG state, overfit-a-batch, bit-exact resume, refusals, the model file."""

from __future__ import annotations

import json
import random
import re
import sys

import numpy as np
import pytest
import torch

from danceanyway.config import ClipConfig
from danceanyway.errors import CheckpointError, ConfigError, OutputExistsError
from danceanyway.training import TrainConfig, train
from danceanyway.training.state import load_train_state, rng_state, set_rng_state
from danceanyway.training.loop import derive_seed
from danceanyway.training.stages import BPSTrainer, RPSTrainer, gather_beats, local_root
from danceanyway.training.trainer import stages_to_run

from fixtures.cli import REPO, run_cli
from fixtures.training import tiny_cache, weights


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    return tiny_cache(tmp_path_factory)


def tiny():
    from danceanyway.config import ModelConfig

    return ModelConfig.preset("tiny")


def quick(**changes) -> TrainConfig:
    return TrainConfig().with_overrides(epochs=1, batch_size=4).replace(**changes)


# --- config ---------------------------------------------------------------------------------
def test_train_config_has_the_paper_defaults_and_round_trips():
    cfg = TrainConfig()
    assert cfg.stage("bps") == (500, 1e-4, (0.5, 0.99), 8)
    assert cfg.stage("rps") == (250, 1e-4, (0.5, 0.99), 8)
    assert cfg.rps_disc_lr == 1e-4
    assert cfg.stage("traj") == (700, 1e-5, (0.8, 0.99), 8)
    assert TrainConfig.from_json(cfg.to_json()) == cfg
    over = cfg.with_overrides(epochs=3, batch_size=2, lr=1e-3)
    assert [over.stage(s).epochs for s in ("bps", "rps", "traj")] == [3, 3, 3]
    assert over.rps_disc_lr == 1e-3 and over.traj_batch_size == 2


@pytest.mark.parametrize("changes, match", [
    ({"bps_epochs": 0}, r"bps_epochs must be a positive integer, got 0"),
    ({"traj_lr": -1.0}, r"traj_lr must be > 0, got -1.0"),
    ({"rps_betas": (0.5, 1.5)}, r"rps_betas must be two numbers in \[0, 1\)"),
    ({"ablation": "no-gan"}, r"ablation must be one of .*'no-gan'"),
    ({"num_workers": -1}, r"num_workers must be an integer >= 0, got -1"),
    ({"seed": -3}, r"seed must be an integer >= 0, got -3"),
])
def test_train_config_rejects_bad_values(changes, match):
    with pytest.raises(ConfigError, match=match):
        TrainConfig(**changes)


def test_unknown_stage_and_ablation_conflicts_are_config_errors():
    with pytest.raises(ConfigError, match=r"unknown training stage 'gan'"):
        TrainConfig().stage("gan")
    with pytest.raises(ConfigError, match=r"--stage must be one of .* got 'gan'"):
        stages_to_run("gan", "none")
    with pytest.raises(ConfigError, match=r"-BPS ablation trains no BPS"):
        stages_to_run("bps", "no-bps")
    assert stages_to_run("all", "none") == ("bps", "rps", "traj")
    assert stages_to_run("all", "no-bps") == ("rps", "traj")


# --- helpers --------------------------------------------------------------------------------
def test_rng_state_round_trip_restores_all_three_generators():
    torch.manual_seed(1), np.random.seed(2), random.seed(3)
    np.random.randn()  # leaves a cached Gaussian in numpy's state
    state = rng_state()
    first = (torch.rand(3), np.random.rand(3), random.random())
    torch.manual_seed(9), np.random.seed(9), random.seed(9)
    set_rng_state(state)
    again = (torch.rand(3), np.random.rand(3), random.random())
    assert torch.equal(first[0], again[0])
    assert np.array_equal(first[1], again[1])
    assert first[2] == again[2]


def test_derive_seed_is_stable_and_separates_labels():
    assert derive_seed(0, "bps", 3) == derive_seed(0, "bps", 3)
    assert len({derive_seed(0, "bps", 3), derive_seed(0, "bps", 4), derive_seed(0, "rps", 3),
                derive_seed(1, "bps", 3)}) == 4
    assert 0 <= derive_seed(7, "x") < 2**63


def test_gather_beats_and_local_root_have_analytic_answers():
    bones = torch.arange(2 * 5 * 23 * 3, dtype=torch.float32).reshape(2, 5, 23, 3)
    frames = torch.tensor([[4, 0], [1, 3]])
    got = gather_beats(bones, frames)
    assert torch.equal(got[0, 0], bones[0, 4]) and torch.equal(got[1, 1], bones[1, 3])
    root = torch.tensor([[[1.0, 0.9, 2.0], [1.5, 1.0, 2.5]]])
    assert torch.allclose(local_root(root), torch.tensor([[[0.0, 0.9, 0.0], [0.5, 1.0, 0.5]]]))


# --- learning -------------------------------------------------------------------------------
def _one_batch(trainer):
    """The stage's first training batch, unshuffled: the first ``batch_size`` clips."""
    loader = torch.utils.data.DataLoader(trainer.train_set, batch_size=trainer.hyper.batch_size, shuffle=False)
    return next(iter(loader))


def test_bps_overfits_one_batch(cache, tmp_path):
    trainer = BPSTrainer(cache_dir=cache, run_dir=tmp_path, model_config=tiny(),
                         train_config=quick(bps_lr=3e-3), quiet=True)
    batch = _one_batch(trainer)
    trainer.train_mode()
    losses = [trainer.train_step(batch)["loss"] for _ in range(40)]
    assert np.isfinite(losses).all()
    assert losses[-1] < 0.3 * losses[0], (losses[0], losses[-1])


def test_rps_reconstruction_falls_on_one_batch(cache, tmp_path):
    # A few alternating D/G steps (with the GAN and RTC terms on) must still fit one batch.
    cfg = quick(rps_lr=1e-2, ablation="no-bps").with_overrides(batch_size=2)
    trainer = RPSTrainer(cache_dir=cache, run_dir=tmp_path, model_config=tiny(), train_config=cfg,
                         quiet=True)
    batch = _one_batch(trainer)
    with torch.no_grad():
        start = float(trainer.val_loss(batch))
    trainer.train_mode()
    for _ in range(12):
        parts = trainer.train_step(batch)
    assert np.isfinite(list(parts.values())).all()
    assert {"loss", "pm", "lm", "gen", "rtc", "disc"} <= parts.keys()
    for net in trainer.bare.values():
        net.eval()
    with torch.no_grad():
        assert float(trainer.val_loss(batch)) < 0.3 * start


# --- runs, resume, refusals -----------------------------------------------------------------
def _run(cache, out, **kw):
    kw.setdefault("stage", "bps")
    kw.setdefault("train_config", quick())
    return train(cache_dir=cache, run_dir=out, model_config=tiny(), clip_config=ClipConfig(),
                 device="cpu", quiet=True, **kw)


# batch 7: two steps an epoch on the 14 training clips
FULL = TrainConfig().with_overrides(batch_size=7).replace(bps_epochs=4, rps_epochs=2, traj_epochs=1)


@pytest.fixture(scope="module")
def straight(cache, tmp_path_factory):
    """A finished run of all three stages (read-only for the tests that share it)."""
    out = tmp_path_factory.mktemp("straight")
    _run(cache, out, stage="all", train_config=FULL)
    return out


def test_resumed_training_is_bit_identical_to_straight_training(cache, straight, tmp_path):
    split = tmp_path / "split"
    # Each stage is stopped half-way and resumed before the next stage starts, as a user whose
    # run died would do it (a later stage trains on the earlier one's best weights).
    for stage, half in (("bps", 2), ("rps", 1)):
        (first,) = _run(cache, split, stage=stage, train_config=FULL.replace(**{f"{stage}_epochs": half}))
        assert first.epochs_done == half
        (second,) = _run(cache, split, stage=stage, resume=True, train_config=FULL)
        assert second.epochs_done == 2 * half and not second.skipped
    for stage in ("bps", "rps"):
        a, b = weights(straight / stage / "last.pt"), weights(split / stage / "last.pt")
        assert a.keys() == b.keys()
        for net in a:
            for key in a[net]:
                assert torch.equal(a[net][key], b[net][key]), (stage, net, key)
    a = torch.load(straight / "bps" / "last.pt", weights_only=True)
    b = torch.load(split / "bps" / "last.pt", weights_only=True)
    assert a["epoch"] == b["epoch"] == 4 and a["step"] == b["step"]
    assert a["best_val"] == b["best_val"]
    # The resumed log has no duplicated records: one per epoch.
    epochs = [json.loads(l)["epoch"] for l in (split / "bps" / "log.jsonl").read_text().splitlines()
              if json.loads(l)["type"] == "epoch"]
    assert epochs == [1, 2, 3, 4]


def test_finished_stage_is_skipped_on_resume_and_protected_without_it(cache, tmp_path):
    _run(cache, tmp_path, max_steps=2)
    before = weights(tmp_path / "bps" / "last.pt")
    (result,) = _run(cache, tmp_path, max_steps=2, resume=True)
    assert result.skipped and result.steps == 2
    with pytest.raises(OutputExistsError, match=r"bps[/\\]last.pt: stage 'bps' of this run was already started"):
        _run(cache, tmp_path, max_steps=2)
    assert torch.equal(before["bps"][next(iter(before["bps"]))],
                       weights(tmp_path / "bps" / "last.pt")["bps"][next(iter(before["bps"]))])
    with pytest.raises(CheckpointError, match=r"trained with ablation 'none', resuming with 'no-rtc'"):
        _run(cache, tmp_path, max_steps=3, resume=True, train_config=quick(ablation="no-rtc"))
    changed = [({"recipe": "paper"}, r"trained with recipe 'dance', resuming with 'paper'; pass the same --recipe"),
               ({"bps_lr": 3e-4}, r"trained with lr 0.0001, resuming with 0.0003; pass the same --lr"),
               ({"bps_batch_size": 5}, r"trained with batch size 4, resuming with 5; pass the same --batch-size"),
               ({"seed": 3}, r"trained with seed 0, resuming with 3; pass the same --seed"),
               ({"bps_betas": (0.9, 0.99)}, r"trained with betas \[0.5, 0.99\], resuming with")]
    for change, message in changed:
        with pytest.raises(CheckpointError, match=message):
            _run(cache, tmp_path, max_steps=3, resume=True, train_config=quick(**change))
    # Another stage's settings, and more epochs, are not this stage's business.
    (result,) = _run(cache, tmp_path, max_steps=2, resume=True, train_config=quick(rps_lr=1e-3, traj_batch_size=2))
    assert result.skipped
    (result,) = _run(cache, tmp_path, max_steps=1, overwrite=True)
    assert result.steps == 1 and not result.skipped


def test_corrupt_and_incompatible_checkpoints_are_refused(cache, tmp_path):
    from danceanyway.config import ModelConfig

    _run(cache, tmp_path, max_steps=1)
    last = tmp_path / "bps" / "last.pt"
    with pytest.raises(CheckpointError, match=r"checkpoint of stage 'bps', expected 'rps'"):
        load_train_state(last, stage="rps")
    other = dict(ModelConfig.preset("paper").to_dict())
    with pytest.raises(CheckpointError, match=r"trained with a different model config"):
        load_train_state(last, stage="bps", model_config=other)
    last.write_bytes(last.read_bytes()[:200])
    with pytest.raises(CheckpointError, match=r"last.pt: not a readable checkpoint"):
        _run(cache, tmp_path, max_steps=2, resume=True)
    res = run_cli("train", "--data", str(cache), "--out", str(tmp_path), "--stage", "bps", "--preset",
                  "tiny", "--resume", "--quiet", "--device", "cpu")
    assert res.returncode == 1
    assert res.stderr.strip().count("\n") == 0 and "not a readable checkpoint" in res.stderr


@pytest.mark.parametrize("extra, match", [
    (["--resume", "--overwrite"], r"--resume and --overwrite exclude each other"),
    (["--epochs", "0"], r"--epochs must be a positive integer, got 0"),
    (["--lr", "-1"], r"--lr must be > 0, got -1.0"),
])
def test_cli_rejects_bad_arguments_in_one_line(cache, tmp_path, capsys, extra, match):
    from danceanyway.cli import main

    code = main(["train", "--data", str(cache), "--out", str(tmp_path), "--quiet", *extra])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert re.search(match, err), err
    assert not (tmp_path / "bps").exists()


def test_later_stage_needs_the_earlier_one(cache, tmp_path):
    with pytest.raises(CheckpointError, match=r"bps[/\\]best.pt: not found; .*train it first"):
        _run(cache, tmp_path, stage="rps")


def test_stage_all_writes_a_loadable_model_file(straight, tmp_path):
    from danceanyway.models import DanceAnyWayModel

    payload = torch.load(straight / "model.pt", map_location="cpu", weights_only=True)
    assert payload["kind"] == "model" and payload["stages"] == ["bps", "rps", "traj"]
    clip = ClipConfig()
    bank = payload["seed_bank"]
    assert bank["bones"].shape[1:] == (clip.seed_frames, 23, 3)
    assert bank["root"].shape == bank["bones"].shape[:2] + (3,)
    assert 1 <= bank["bones"].shape[0] <= 64
    assert torch.allclose(bank["root"][:, 0, [0, 2]], torch.zeros(1))
    assert torch.allclose(bank["bones"].norm(dim=-1), torch.ones(1), atol=1e-4)
    model = DanceAnyWayModel.from_payload(payload)
    best = torch.load(straight / "traj" / "best.pt", weights_only=True)["nets"]["traj"]
    for key, value in model.traj.state_dict().items():
        assert torch.equal(value, best[key])
    for stage in ("bps", "rps", "traj"):
        records = [json.loads(l) for l in (straight / stage / "log.jsonl").read_text().splitlines()]
        assert records[0]["type"] == "step" and records[0]["step"] == 1
        assert records[-1]["type"] == "epoch" and np.isfinite(records[-1]["val"])
    rps_first = json.loads((straight / "rps" / "log.jsonl").read_text().splitlines()[0])
    assert "disc" in rps_first
    # The loss-curve script reads these logs.
    sys.path.insert(0, str(REPO / "scripts"))
    try:
        from plot_losses import plot_run
    finally:
        sys.path.pop(0)
    png = plot_run(straight, tmp_path / "losses.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_bps_ablation_skips_bps_and_the_model_file_says_so(cache, tmp_path):
    results = _run(cache, tmp_path, stage="all", max_steps=1, train_config=quick(ablation="no-bps"))
    assert [r.stage for r in results] == ["rps", "traj"]
    assert not (tmp_path / "bps").exists()
    payload = torch.load(tmp_path / "model.pt", weights_only=True)
    assert payload["stages"] == ["rps", "traj"] and payload["ablation"] == "no-bps"


def test_dance_rps_keeps_its_last_epoch_and_bps_its_best(straight):
    """The dance recipe's RPS model is its last epoch (its validation does not see what the GAN
    term buys); every other stage keeps its best validation."""
    for stage, keeps_last in (("rps", True), ("bps", False)):
        best = torch.load(straight / stage / "best.pt", weights_only=True)
        last = torch.load(straight / stage / "last.pt", weights_only=True)
        epochs = [json.loads(line) for line in (straight / stage / "log.jsonl").read_text().splitlines()]
        epochs = [e for e in epochs if e["type"] == "epoch"]
        if keeps_last:
            assert best["epoch"] == last["epoch"] == len(epochs) and all(e["best"] for e in epochs)
        else:
            assert best["epoch"] == 1 + min(range(len(epochs)), key=lambda k: epochs[k]["val"])


def test_every_stage_says_whether_it_keeps_its_last_epoch_as_a_bool():
    """``keeps_last`` is a property of every stage (a decorator above it once made it a bound
    method: always true, so a stage whose validation got worse failed to log its epoch)."""
    import inspect

    from danceanyway.training.loop import StageTrainer
    from danceanyway.training.stages import TRAINERS

    for cls in (StageTrainer, *TRAINERS.values()):
        assert isinstance(inspect.getattr_static(cls, "keeps_last"), property), cls.__name__
