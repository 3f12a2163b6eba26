"""Losses against hand-computed values: pose/leg motion, GAN, root translation, RTC, totals."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from danceanyway.errors import ConfigError
from danceanyway.losses import (LEG_BONES, LossWeights, bps_loss, discriminator_loss, femur_shin_angles,
                                generator_loss, leg_motion_loss, pose_motion_loss, root_translation_loss,
                                rps_generator_loss, rtc_loss, rtc_pairs, segment_starts)
from danceanyway.skeleton import JOINT_INDEX, REST_OFFSETS


def rest_bones(b: int = 1, t: int = 4) -> torch.Tensor:
    """Unit bones of the rest pose (straight legs), (b, t, 23, 3)."""
    off = torch.tensor(REST_OFFSETS[1:], dtype=torch.float32)
    return (off / off.norm(dim=-1, keepdim=True)).expand(b, t, 23, 3).clone()


def bend_left_knee(bones: torch.Tensor, frames: slice, shin: torch.Tensor) -> torch.Tensor:
    out = bones.clone()
    out[:, frames, JOINT_INDEX["left_ankle"] - 1] = shin
    return out


# ------------------------------------------------------------------------------- pose motion


def test_pose_motion_loss_hand_computed():
    target = torch.zeros(1, 3, 1)
    pred = torch.tensor([0.0, 1.0, 3.0]).view(1, 3, 1)
    # positions (0 + 1 + 9) / 3, velocities (1, 2) -> (1 + 4) / 2
    assert pose_motion_loss(pred, target).item() == pytest.approx(10 / 3 + 5 / 2)
    # smooth L1: positions (0 + 0.5 + 2.5) / 3, velocities (0.5 + 1.5) / 2
    assert pose_motion_loss(pred, target, kind="smooth_l1").item() == pytest.approx(1.0 + 1.0)
    # a constant offset has no velocity error
    assert pose_motion_loss(target + 2.0, target).item() == pytest.approx(4.0)


def test_pose_motion_loss_mask():
    target = torch.zeros(2, 4, 23, 3)
    pred = torch.zeros(2, 4, 23, 3)
    pred[1, 3] = 10.0  # only in a masked frame
    mask = torch.tensor([[True] * 4, [True, True, True, False]])
    assert pose_motion_loss(pred, target, mask=mask).item() == 0.0
    assert pose_motion_loss(pred, target).item() > 0.0
    # nothing counted -> 0 with a graph
    pred.requires_grad_(True)
    empty = pose_motion_loss(pred, target, mask=torch.zeros(2, 4, dtype=torch.bool))
    empty.backward()
    assert empty.item() == 0.0 and pred.grad.abs().sum() == 0


def test_pose_motion_loss_errors():
    x = torch.zeros(1, 3, 2)
    with pytest.raises(ConfigError, match="loss kind must be 'mse' or 'smooth_l1', got 'l1'"):
        pose_motion_loss(x, x, kind="l1")
    with pytest.raises(ConfigError, match="pred \\(1, 3, 2\\) and target \\(1, 2, 2\\) must have"):
        pose_motion_loss(x, x[:, :2])
    with pytest.raises(ConfigError, match="mask must be a \\(1, 3\\) bool tensor"):
        pose_motion_loss(x, x, mask=torch.ones(1, 3))


# ------------------------------------------------------------------------------- leg motion


def test_leg_bones_are_femur_and_shin():
    assert LEG_BONES == ((JOINT_INDEX["left_knee"] - 1, JOINT_INDEX["left_ankle"] - 1),
                         (JOINT_INDEX["right_knee"] - 1, JOINT_INDEX["right_ankle"] - 1))


def test_femur_shin_angle_hand_computed():
    bones = rest_bones()
    femur = bones[0, 0, LEG_BONES[0][0]]
    perp = torch.linalg.cross(femur, torch.tensor([1.0, 0.0, 0.0]))
    perp = perp / perp.norm()
    bent = bend_left_knee(bones, slice(None), perp)
    ang = femur_shin_angles(bent)
    assert ang[..., 0] == pytest.approx(math.pi / 2, abs=1e-5)
    rest = femur_shin_angles(bones)[0, 0]
    f, s = (torch.tensor(REST_OFFSETS[JOINT_INDEX[n]]) for n in ("right_knee", "right_ankle"))
    expected = math.acos(float(f @ s / (f.norm() * s.norm())))
    assert rest[1].item() == pytest.approx(expected, abs=1e-5)


def test_leg_motion_loss_bending_one_knee():
    target = rest_bones(t=4)
    femur = target[0, 0, LEG_BONES[0][0]]
    perp = torch.linalg.cross(femur, torch.tensor([1.0, 0.0, 0.0]))
    perp = perp / perp.norm()
    theta0 = femur_shin_angles(target)[0, 0, 0].item()
    d = math.pi / 2 - theta0  # > 1: smooth L1 is |d| - 0.5
    # bent in every frame: an angle error only, on one of two legs
    pred = bend_left_knee(target, slice(None), perp)
    assert leg_motion_loss(pred, target).item() == pytest.approx(0.3 * (d - 0.5) / 2, rel=1e-4)
    # bent in the last frame only: angle error in 1 of 8 entries, velocity in 1 of 6
    pred = bend_left_knee(target, slice(3, 4), perp)
    expected = 0.3 * (d - 0.5) / 8 + 0.7 * (d - 0.5) / 6
    assert leg_motion_loss(pred, target).item() == pytest.approx(expected, rel=1e-4)
    assert leg_motion_loss(target, target).item() == 0.0


def test_leg_motion_loss_gradient_finite_on_straight_leg():
    bones = rest_bones()
    bones[:, :, LEG_BONES[0][1]] = bones[:, :, LEG_BONES[0][0]]  # perfectly straight
    pred = bones.clone().requires_grad_(True)
    leg_motion_loss(pred, rest_bones()).backward()
    assert torch.isfinite(pred.grad).all()


# ------------------------------------------------------------------------------- GAN, root


def test_gan_losses():
    zero = torch.zeros(4)
    assert generator_loss(zero).item() == pytest.approx(math.log(2))
    assert discriminator_loss(zero, zero).item() == pytest.approx(2 * math.log(2))
    big = torch.full((4,), 30.0)
    assert generator_loss(big).item() == pytest.approx(0.0, abs=1e-9)
    assert discriminator_loss(big, -big).item() == pytest.approx(0.0, abs=1e-9)
    assert generator_loss(-big).item() == pytest.approx(30.0, rel=1e-6)  # non-saturating


def test_root_translation_loss_hand_computed():
    target = torch.zeros(1, 3, 3)
    pred = torch.zeros(1, 3, 3)
    pred[0, :, 0] = torch.tensor([0.0, 1.0, 3.0])
    # positions MSE (0 + 1 + 9) / 9 entries, velocity smooth L1 (0.5 + 1.5) / 6 entries
    assert root_translation_loss(pred, target).item() == pytest.approx(10 / 9 + 2 / 6)


# ------------------------------------------------------------------------------- RTC


def test_segments_of_the_paper():
    starts = segment_starts(70, segment=25, stride=5)
    assert starts.tolist() == list(range(0, 50, 5))
    with pytest.raises(ConfigError, match="segment=25 is longer than the sequence \\(20 frames\\)"):
        segment_starts(20, segment=25, stride=5)


def test_rtc_identical_segments_give_one():
    z = torch.ones(2, 70, 8)
    u = torch.randn(2, 70, 23, 3)
    for mode in ("random", "fixed", "all"):
        assert rtc_loss(z, u, mode=mode, generator=torch.Generator().manual_seed(0)).item() == pytest.approx(1.0)


def test_rtc_orthogonal_segments_give_zero():
    z = torch.zeros(1, 70, 4)
    z[:, :25, 0] = 1.0
    z[:, 25:, 1] = 1.0
    u = torch.randn(1, 70, 23, 3)
    # fixed anchor = segment 0 (frames 0..24); every non-overlapping partner starts at >= 25
    assert rtc_loss(z, u, mode="fixed").item() == pytest.approx(0.0, abs=1e-7)


def test_rtc_partner_is_the_least_similar_non_overlapping_segment():
    u = torch.ones(1, 70, 2)
    u[:, 35:60] = torch.tensor([1.0, -1.0])  # segment 7 (frames 35..59) is orthogonal to segment 0
    n, n_bar = rtc_pairs(u, mode="fixed")
    assert n.tolist() == [0] and n_bar.tolist() == [7]


def test_rtc_random_anchor_reproducible_and_never_overlapping():
    u = torch.randn(64, 70, 23, 3, generator=torch.Generator().manual_seed(0))
    n1, nb1 = rtc_pairs(u, generator=torch.Generator().manual_seed(1))
    n2, nb2 = rtc_pairs(u, generator=torch.Generator().manual_seed(1))
    n3, _ = rtc_pairs(u, generator=torch.Generator().manual_seed(2))
    assert torch.equal(n1, n2) and torch.equal(nb1, nb2)
    assert not torch.equal(n1, n3)
    assert len(set(n1.tolist())) > 3  # drawn per batch element
    starts = segment_starts(70, segment=25, stride=5)
    assert ((starts[n1] - starts[nb1]).abs() >= 25).all()
    # brute force: n̄ minimises |cossim| among the non-overlapping segments
    for i in range(4):
        seg = lambda s: u[i, s:s + 25].flatten()  # noqa: E731
        a = int(starts[n1[i]])
        options = [int(s) for s in starts if abs(int(s) - a) >= 25]
        cos = [abs(torch.nn.functional.cosine_similarity(seg(a), seg(s), dim=0).item()) for s in options]
        assert int(starts[nb1[i]]) == options[int(np.argmin(cos))]


def test_rtc_gradient_flows_to_z_only():
    z = torch.randn(2, 70, 6, requires_grad=True)
    u = torch.randn(2, 70, 23, 3, requires_grad=True)
    rtc_loss(z, u, generator=torch.Generator().manual_seed(0)).backward()
    assert z.grad.abs().sum() > 0 and u.grad is None


def test_rtc_errors():
    with pytest.raises(ConfigError, match="no two non-overlapping segments of 25 frames in 40 frames"):
        rtc_loss(torch.ones(1, 40, 3), torch.ones(1, 40, 3))
    with pytest.raises(ConfigError, match="no two non-overlapping segments of 25 frames in 40 frames"):
        rtc_loss(torch.ones(1, 40, 3), torch.ones(1, 40, 3), mode="all")
    with pytest.raises(ConfigError, match="mode must be one of \\['random', 'fixed', 'all'\\], got 'best'"):
        rtc_loss(torch.ones(1, 70, 3), torch.ones(1, 70, 3), mode="best")
    with pytest.raises(ConfigError, match="rtc_pairs: mode must be 'random' or 'fixed', got 'all'"):
        rtc_pairs(torch.ones(1, 70, 3), mode="all")
    with pytest.raises(ConfigError, match="must share \\(b, t\\)"):
        rtc_loss(torch.ones(1, 70, 3), torch.ones(1, 60, 3))


# ------------------------------------------------------------------------------- totals


def test_bps_and_rps_totals_are_the_weighted_sums():
    g = torch.Generator().manual_seed(0)
    target = torch.nn.functional.normalize(torch.randn(2, 70, 23, 3, generator=g), dim=-1)
    pred = torch.nn.functional.normalize(torch.randn(2, 70, 23, 3, generator=g), dim=-1)
    mask = torch.rand(2, 70, generator=g) > 0.3
    total, parts = bps_loss(pred, target, mask=mask)
    pm = pose_motion_loss(pred, target, kind="mse", mask=mask)
    lm = leg_motion_loss(pred, target, mask=mask)
    assert total.item() == pytest.approx(5 * pm.item() + 3e-3 * lm.item(), rel=1e-6)
    assert parts["pm"].item() == pytest.approx(pm.item())

    z = torch.randn(2, 70, 8, generator=g)
    logits = torch.randn(2, generator=g)
    total, parts = rps_generator_loss(pred, target, z=z, fake_logits=logits,
                                      generator=torch.Generator().manual_seed(3))
    rtc = rtc_loss(z, target, generator=torch.Generator().manual_seed(3))
    expected = (5 * pose_motion_loss(pred, target, kind="smooth_l1").item()
                + 3e-3 * leg_motion_loss(pred, target).item() + 5e-2 * generator_loss(logits).item()
                + 0.1 * rtc.item())
    assert total.item() == pytest.approx(expected, rel=1e-6)
    assert set(parts) == {"pm", "lm", "gen", "rtc"}
    bare, parts = rps_generator_loss(pred, target, z=z, fake_logits=None, rtc_mode=None)
    assert set(parts) == {"pm", "lm"}
    assert bare.item() == pytest.approx(5 * parts["pm"].item() + 3e-3 * parts["lm"].item(), rel=1e-6)


def test_loss_weights_config():
    w = LossWeights(rtc=0.5)
    assert LossWeights.from_json(w.to_json()) == w
    with pytest.raises(ConfigError, match="LossWeights.gen must be a number >= 0, got -1"):
        LossWeights(gen=-1)
    with pytest.raises(ConfigError, match="LossWeights.rtc_segment must be a positive int, got 0"):
        LossWeights(rtc_segment=0)
    with pytest.raises(ConfigError, match="unknown keys \\['beta'\\]"):
        LossWeights.from_dict({"beta": 1.0})


def test_rps_generator_rtc_covers_only_the_repletion_frames():
    import torch

    from danceanyway.errors import ConfigError
    from danceanyway.losses import rps_generator_loss

    g = torch.Generator().manual_seed(0)
    target = torch.nn.functional.normalize(torch.randn(2, 70, 23, 3, generator=g), dim=-1)
    pred = torch.nn.functional.normalize(torch.randn(2, 70, 23, 3, generator=g), dim=-1)
    z = torch.randn(2, 70, 48, generator=g)

    def rtc(zz):
        _, parts = rps_generator_loss(pred, target, z=zz, rtc_start=20,
                                      generator=torch.Generator().manual_seed(1))
        return parts["rtc"]

    base = rtc(z)
    seed_changed = z.clone()
    seed_changed[:, :20] = torch.randn(2, 20, 48, generator=g)
    assert torch.equal(rtc(seed_changed), base)  # the seed frames are not in any segment
    rep_changed = z.clone()
    rep_changed[:, 20:] = torch.randn(2, 50, 48, generator=g)
    assert not torch.equal(rtc(rep_changed), base)
    with pytest.raises(ConfigError, match="rtc_start=70 must lie in"):
        rps_generator_loss(pred, target, z=z, rtc_start=70)
