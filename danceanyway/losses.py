"""Training losses (paper §4.1 and appendix A): pose/leg motion, GAN, root translation, RTC.

Shape legend: b batch, t frames (or beat slots), k = 23 bones, c channels.
Masks are (b, t) bool, True = counts; a forward difference counts when both its frames do.
Every mean is over the counted elements only, so padded beat slots never reach a gradient.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from .config import _Config
from .errors import ConfigError
from .skeleton import JOINT_INDEX

RTC_MODES: tuple[str, ...] = ("random", "fixed", "all")

# femur = hip -> knee (bone of the knee joint), shin = knee -> ankle (bone of the ankle joint)
LEG_BONES: tuple[tuple[int, int], ...] = tuple(
    (JOINT_INDEX[f"{side}_knee"] - 1, JOINT_INDEX[f"{side}_ankle"] - 1) for side in ("left", "right")
)


@dataclass(frozen=True)
class LossWeights(_Config):
    """Weights of the total losses (appendix A) and the RTC geometry (§4.2).

    ``rtc`` is not given by the paper; 0.1 keeps it on the order of the GAN term (both lie in
    [0, 1] before weighting) without dominating the pose terms.
    """

    pm: float = 5.0
    lm: float = 3e-3
    gen: float = 5e-2
    rtc: float = 0.1
    rtc_segment: int = 25  # m
    rtc_stride: int = 5  # d
    # Not in the paper (0 = the paper's losses): motion statistics, see motion_statistics_loss.
    ms: float = 0.0

    def __post_init__(self) -> None:
        for name in ("pm", "lm", "gen", "rtc", "ms"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or value < 0:
                raise ConfigError(f"LossWeights.{name} must be a number >= 0, got {value!r}")
        for name in ("rtc_segment", "rtc_stride"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ConfigError(f"LossWeights.{name} must be a positive int, got {value!r}")


# ---------------------------------------------------------------------------------------------
# helpers


def _check_pair(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None, name: str) -> None:
    if pred.shape != target.shape or pred.ndim < 2:
        raise ConfigError(f"{name}: pred {tuple(pred.shape)} and target {tuple(target.shape)} must have "
                          f"the same (b, t, ...) shape")
    if mask is not None and (mask.shape != pred.shape[:2] or mask.dtype != torch.bool):
        raise ConfigError(f"{name}: mask must be a {tuple(pred.shape[:2])} bool tensor, got "
                          f"{tuple(mask.shape)} {mask.dtype}")


def _masked_mean(err: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Mean of elementwise ``err`` (b, t, ...) over frames where ``mask`` (b, t); 0 if none."""
    if mask is None:
        return err.mean()
    w = mask.to(err.dtype).reshape(*mask.shape, *([1] * (err.ndim - 2))).expand_as(err)
    # Multiplying (not indexing) keeps the graph intact when no element counts.
    return (err * w).sum() / w.sum().clamp_min(1.0)


def _distance(pred: torch.Tensor, target: torch.Tensor, kind: str) -> torch.Tensor:
    if kind == "mse":
        return (pred - target).square()
    if kind == "smooth_l1":
        return F.smooth_l1_loss(pred, target, reduction="none")
    raise ConfigError(f"loss kind must be 'mse' or 'smooth_l1', got {kind!r}")


def _velocity_mask(mask: torch.Tensor | None) -> torch.Tensor | None:
    return None if mask is None else mask[:, 1:] & mask[:, :-1]


def _position_velocity(pred: torch.Tensor, target: torch.Tensor, *, pose_kind: str, vel_kind: str,
                       mask: torch.Tensor | None, lambda_pose: float, lambda_vel: float) -> torch.Tensor:
    pose = _masked_mean(_distance(pred, target, pose_kind), mask)
    if pred.shape[1] < 2:
        return lambda_pose * pose
    vel = _masked_mean(_distance(pred.diff(dim=1), target.diff(dim=1), vel_kind), _velocity_mask(mask))
    return lambda_pose * pose + lambda_vel * vel


# ---------------------------------------------------------------------------------------------
# losses


def pose_motion_loss(pred: torch.Tensor, target: torch.Tensor, *, kind: str = "mse",
                     mask: torch.Tensor | None = None, lambda_pose: float = 1.0,
                     lambda_vel: float = 1.0) -> torch.Tensor:
    """L_pm: distance of poses plus distance of their forward differences along axis 1.

    Parameters
    ----------
    pred, target : torch.Tensor [shape=(b, t, ...)]
    kind : {"mse", "smooth_l1"}
        MSE for BPS, smooth L1 for RPS.
    mask : torch.Tensor [shape=(b, t), bool], optional
    """
    _check_pair(pred, target, mask, "pose_motion_loss")
    return _position_velocity(pred, target, pose_kind=kind, vel_kind=kind, mask=mask,
                              lambda_pose=lambda_pose, lambda_vel=lambda_vel)


def femur_shin_angles(bones: torch.Tensor) -> torch.Tensor:
    """Angle (radians) between femur and shin of both legs: (b, t, 23, 3) -> (b, t, 2) [left, right].

    ``atan2(|f x s|, f . s)`` is used instead of ``acos``: its gradient stays finite at a
    straight leg (0 rad), the most common pose.
    """
    idx = torch.tensor(LEG_BONES, device=bones.device)
    femur, shin = bones[:, :, idx[:, 0]], bones[:, :, idx[:, 1]]
    cross = torch.linalg.cross(femur, shin, dim=-1)
    sin = (cross.square().sum(-1) + 1e-12).sqrt()
    return torch.atan2(sin, (femur * shin).sum(-1))


def leg_motion_loss(pred_bones: torch.Tensor, target_bones: torch.Tensor, *,
                    mask: torch.Tensor | None = None, lambda_pose: float = 0.3,
                    lambda_vel: float = 0.7) -> torch.Tensor:
    """L_lm: smooth L1 on femur-shin angles θ (0.3) and angular velocities ω (0.7), both legs.

    Parameters
    ----------
    pred_bones, target_bones : torch.Tensor [shape=(b, t, 23, 3)]
    mask : torch.Tensor [shape=(b, t), bool], optional
    """
    _check_pair(pred_bones, target_bones, mask, "leg_motion_loss")
    return _position_velocity(femur_shin_angles(pred_bones), femur_shin_angles(target_bones),
                              pose_kind="smooth_l1", vel_kind="smooth_l1", mask=mask,
                              lambda_pose=lambda_pose, lambda_vel=lambda_vel)


def generator_loss(fake_logits: torch.Tensor) -> torch.Tensor:
    """L_gen = -E[log D(fake)] (non-saturating), from logits (b,)."""
    return F.binary_cross_entropy_with_logits(fake_logits, torch.ones_like(fake_logits))


def discriminator_loss(real_logits: torch.Tensor, fake_logits: torch.Tensor) -> torch.Tensor:
    """L_disc = -E[log D(real)] - E[log(1 - D(fake))], from logits (b,)."""
    return (F.binary_cross_entropy_with_logits(real_logits, torch.ones_like(real_logits))
            + F.binary_cross_entropy_with_logits(fake_logits, torch.zeros_like(fake_logits)))


def root_translation_loss(pred: torch.Tensor, target: torch.Tensor, *,
                          mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_rt: MSE on root positions + smooth L1 on their forward differences, (b, t, 3)."""
    _check_pair(pred, target, mask, "root_translation_loss")
    return _position_velocity(pred, target, pose_kind="mse", vel_kind="smooth_l1", mask=mask,
                              lambda_pose=1.0, lambda_vel=1.0)


# ---------------------------------------------------------------------------------------------
# RTC


def segment_starts(frames: int, *, segment: int, stride: int) -> torch.Tensor:
    """Start frames of the overlapping segments ``[s, s + segment)`` that fit in ``frames``."""
    if segment > frames:
        raise ConfigError(f"rtc: segment={segment} is longer than the sequence ({frames} frames)")
    return torch.arange(0, frames - segment + 1, stride)


def _segments(x: torch.Tensor, starts: torch.Tensor, segment: int) -> torch.Tensor:
    """(b, t, ...) -> (b, n_segments, segment * prod(...)) flattened segments."""
    idx = starts[:, None].to(x.device) + torch.arange(segment, device=x.device)
    return x[:, idx].flatten(2)


def _cos_matrix(seg: torch.Tensor) -> torch.Tensor:
    """(b, n, c) -> (b, n, n) cosine similarities."""
    unit = F.normalize(seg, dim=-1, eps=1e-8)
    return unit @ unit.transpose(1, 2)


def rtc_pairs(u: torch.Tensor, *, segment: int = 25, stride: int = 5,
              generator: torch.Generator | None = None, mode: str = "random") -> tuple[torch.Tensor, torch.Tensor]:
    """The RTC segment pair of every batch element: the anchor n and its partner n̄.

    n is drawn uniformly per batch element (``mode="random"``, via ``torch.randint`` with
    ``generator``) among the segments that have a non-overlapping partner, or is the first such
    segment (``"fixed"``); n̄ is the non-overlapping segment with the smallest |cossim| to n in
    ``u`` (ground truth).

    Parameters
    ----------
    u : torch.Tensor [shape=(b, t, ...)]
    generator : torch.Generator, optional
        A CPU generator (the draw happens on the CPU, then moves to ``u``'s device).

    Returns
    -------
    n, n_bar : torch.Tensor [shape=(b,), int64]
        Segment indices; segment i covers frames ``[i * stride, i * stride + segment)``.
    """
    if mode not in ("random", "fixed"):
        raise ConfigError(f"rtc_pairs: mode must be 'random' or 'fixed', got {mode!r}")
    b, t = u.shape[:2]
    starts = segment_starts(t, segment=segment, stride=stride)
    apart = (starts[:, None] - starts[None, :]).abs() >= segment  # (n, n) non-overlapping
    candidates = torch.nonzero(apart.any(dim=1)).flatten()
    if candidates.numel() == 0:
        raise ConfigError(f"rtc: no two non-overlapping segments of {segment} frames in {t} frames "
                          f"(need at least {2 * segment})")
    if mode == "random":
        pick = torch.randint(len(candidates), (b,), generator=generator)
        n = candidates[pick]
    else:
        n = candidates[:1].expand(b)
    with torch.no_grad():
        cos = _cos_matrix(_segments(u.detach(), starts, segment)).abs()  # (b, n, n)
        row = cos[torch.arange(b, device=cos.device), n.to(cos.device)]
        row = row.masked_fill(~apart[n].to(cos.device), float("inf"))
        n_bar = row.argmin(dim=1)
    return n.to(u.device), n_bar.to(u.device)


def rtc_loss(z: torch.Tensor, u: torch.Tensor, *, segment: int = 25, stride: int = 5,
             generator: torch.Generator | None = None, mode: str = "random") -> torch.Tensor:
    """Randomized temporal contrastive loss L_RTC = |cossim(Z_n, Z_n̄)|, mean over the batch.

    Parameters
    ----------
    z : torch.Tensor [shape=(b, t, d_z)]
        RPS latent sequence Z_R.
    u : torch.Tensor [shape=(b, t, ...)]
        Ground-truth poses; choose n̄ (no gradient flows through u).
    segment, stride : int
        m and d of the paper (25, 5).
    generator : torch.Generator, optional
        CPU generator for the random anchor.
    mode : {"random", "fixed", "all"}
        "random" (the paper), "fixed" (n = first segment; the "-rand." ablation), or "all":
        the mean |cossim| over every non-overlapping pair of segments of ``z`` (u unused).
    """
    if mode not in RTC_MODES:
        raise ConfigError(f"rtc_loss: mode must be one of {list(RTC_MODES)}, got {mode!r}")
    if z.shape[:2] != u.shape[:2]:
        raise ConfigError(f"rtc_loss: z {tuple(z.shape)} and u {tuple(u.shape)} must share (b, t)")
    b, t = z.shape[:2]
    starts = segment_starts(t, segment=segment, stride=stride)
    if mode == "all":
        apart = (starts[:, None] - starts[None, :]).abs() >= segment
        upper = torch.triu(apart, diagonal=1).to(z.device)
        if not upper.any():
            raise ConfigError(f"rtc: no two non-overlapping segments of {segment} frames in {t} frames "
                              f"(need at least {2 * segment})")
        cos = _cos_matrix(_segments(z, starts, segment)).abs()
        return cos[:, upper].mean()
    n, n_bar = rtc_pairs(u, segment=segment, stride=stride, generator=generator, mode=mode)
    seg = _segments(z, starts, segment)
    rows = torch.arange(b, device=z.device)
    return F.cosine_similarity(seg[rows, n], seg[rows, n_bar], dim=-1, eps=1e-8).abs().mean()


# ---------------------------------------------------------------------------------------------
# totals


def _mean_step(x: torch.Tensor, mask: torch.Tensor | None, order: int) -> torch.Tensor:
    """Per (batch, bone) mean norm of the ``order``-th forward difference: (b, t, k, 3) -> (b, k)."""
    d = x
    m = mask
    for _ in range(order):
        d = d.diff(dim=1)
        m = _velocity_mask(m)
    norms = d.norm(dim=-1)  # (b, t', k)
    if m is None:
        return norms.mean(dim=1)
    w = m.to(norms.dtype)[..., None]
    return (norms * w).sum(dim=1) / w.sum(dim=1).clamp_min(1.0)


def motion_statistics_loss(pred: torch.Tensor, target: torch.Tensor, *,
                           mask: torch.Tensor | None = None, orders: tuple[int, ...] = (1, 2)
                           ) -> torch.Tensor:
    """L_ms: how fast each bone moves, not where it is (not in the paper; docs/design/training.md and
    docs/findings/paper-recipe-mean-pose.md).

    For every clip and bone, the mean norm of the frame-to-frame change (speed) and of the
    second difference (acceleration) of ``pred`` must match ``target``'s (L1). Unlike L_pm it
    does not depend on the phase of the motion, so it is not minimised by the mean pose: a
    generator that cannot tell *when* a limb swings is still asked to swing it as much as the
    dancer, and the acceleration term keeps that from being jitter.

    Parameters
    ----------
    pred, target : torch.Tensor [shape=(b, t, k, 3)]
    mask : torch.Tensor [shape=(b, t), bool], optional
        Frames (or beat slots) that count; a difference counts when all its frames do.
    orders : tuple of int
        Difference orders to match (1 speed, 2 acceleration).
    """
    _check_pair(pred, target, mask, "motion_statistics_loss")
    total = pred.new_zeros(())
    for order in orders:
        if pred.shape[1] <= order:
            continue
        total = total + (_mean_step(pred, mask, order) - _mean_step(target, mask, order)).abs().mean()
    return total


def bps_loss(pred: torch.Tensor, target: torch.Tensor, *, mask: torch.Tensor | None = None,
             weights: LossWeights = LossWeights(), stats_mask: torch.Tensor | None = None
             ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """L_BPS = 5 L_pm (MSE) + 3e-3 L_lm over beat slots (+ w_ms L_ms on beat speed when ``weights.ms``).

    Parameters
    ----------
    pred, target : torch.Tensor [shape=(b, B, 23, 3)]
    mask : torch.Tensor [shape=(b, B), bool], optional
        The target slots: ``beat_mask & ~seed_beat_mask`` (seed slots are inputs).

    Returns
    -------
    total : torch.Tensor (scalar)
    parts : dict
        ``{"pm": L_pm, "lm": L_lm}`` (unweighted, detached).
    """
    pm = pose_motion_loss(pred, target, kind="mse", mask=mask)
    lm = leg_motion_loss(pred, target, mask=mask)
    total = weights.pm * pm + weights.lm * lm
    parts = {"pm": pm.detach(), "lm": lm.detach()}
    if weights.ms > 0:
        # Speed between consecutive beats, from the last seed beat on: ``stats_mask`` is
        # beat_mask (seed slots of pred are the given poses), see the trainer.
        ms = motion_statistics_loss(pred, target, mask=mask if stats_mask is None else stats_mask,
                                    orders=(1,))
        total = total + weights.ms * ms
        parts["ms"] = ms.detach()
    return total, parts


def rps_generator_loss(pred: torch.Tensor, target: torch.Tensor, *, z: torch.Tensor,
                       fake_logits: torch.Tensor | None = None, rtc_mode: str | None = "random",
                       generator: torch.Generator | None = None, rtc_start: int = 0,
                       weights: LossWeights = LossWeights()) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """L_RPSGen = 5 L_pm (smooth L1) + 3e-3 L_lm + 5e-2 L_gen + λ_rtc L_RTC (+ w_ms L_ms).

    The pose, leg and GAN terms cover all T frames; the RTC segments cover the repletion span
    ``rtc_start..T`` (the frames after the seed, ``rtc_start = T_S``), as the paper defines them.

    Parameters
    ----------
    pred, target : torch.Tensor [shape=(b, T, 23, 3)]
    z : torch.Tensor [shape=(b, T, d_z)]
    fake_logits : torch.Tensor [shape=(b,)], optional
        Discriminator logits of ``pred``; None leaves out L_gen (validation).
    rtc_mode : {"random", "fixed", "all"} or None
        None leaves out L_RTC (the "-RTC" ablation, validation).
    generator : torch.Generator, optional
        CPU generator of the RTC anchor.
    rtc_start : int
        First frame of the RTC span (the seed length T_S in training).

    Returns
    -------
    total, parts : as :func:`bps_loss`, parts ``pm``, ``lm`` and, when used, ``gen``, ``rtc``.
    """
    pm = pose_motion_loss(pred, target, kind="smooth_l1")
    lm = leg_motion_loss(pred, target)
    total = weights.pm * pm + weights.lm * lm
    parts = {"pm": pm.detach(), "lm": lm.detach()}
    if weights.ms > 0:
        # The invented frames, from the last seed frame on (so the first step counts too).
        span = slice(max(rtc_start - 1, 0), None)
        ms = motion_statistics_loss(pred[:, span], target[:, span])
        total = total + weights.ms * ms
        parts["ms"] = ms.detach()
    if fake_logits is not None:
        gen = generator_loss(fake_logits)
        total = total + weights.gen * gen
        parts["gen"] = gen.detach()
    if rtc_mode is not None:
        if not 0 <= rtc_start < z.shape[1]:
            raise ConfigError(f"rps_generator_loss: rtc_start={rtc_start} must lie in [0, {z.shape[1]})")
        rtc = rtc_loss(z[:, rtc_start:], target[:, rtc_start:], segment=weights.rtc_segment,
                       stride=weights.rtc_stride, generator=generator, mode=rtc_mode)
        total = total + weights.rtc * rtc
        parts["rtc"] = rtc.detach()
    return total, parts
