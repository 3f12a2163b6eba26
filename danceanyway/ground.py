"""Grounding: the dance's feet on the floor, a planted foot that holds, and the pelvis height
that follows the legs (numpy and scipy only; issue 32).

Every dance passes through :func:`ground_motion` at its output rate (``upsample.output_motion``
calls it, so ``generate``, the Python API and every export see the same motion). The networks
and the trajectory predictor know nothing of the floor: their pelvis height drifts up through
each window and their planted feet slide (docs/findings/grounding.md). The steps, as an
animation engine's foot IK does them:

1. :func:`pelvis_height`: the height that puts the lowest joint on the floor, plus the short
   rises of the predictor's own height that are real flights (jumps): what the pelvis does above
   the legs' standing height for less than :data:`FLIGHT_SECONDS` is kept; a slow float is not.
2. :func:`foot_contacts`: a foot is planted while its lowest joint is near the floor and it
   moves slowly over it; short gaps and blips are closed.
3. :func:`toe_targets`: each planted toe is held where it landed, on the floor; between plants
   the foot follows its own motion, with the offset of the last plant eased out.
4. :func:`reach`: where a held foot would be out of reach, the pelvis bends down towards it.
5. :func:`leg_ik`: two-bone IK on hip-knee-ankle, the knee in its own bend plane, the foot's
   own direction kept. Only bone *directions* change, so every bone keeps its length exactly.

Shapes: n frames, 23 bones, 24 joints, y up, metres, the floor at y = 0.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d, grey_opening, maximum_filter1d

from .skeleton import JOINT_INDEX, REST_BONE_LENGTHS, bones_to_joints

__all__ = ["CONTACT_HEIGHT", "CONTACT_SPEED", "FLIGHT_MIN", "FLIGHT_SECONDS", "RELEASE_SECONDS",
           "foot_contacts", "ground_motion", "leg_ik", "pelvis_height", "plants", "reach", "toe_targets"]

#: A foot is planted while its lowest joint is this close to the floor (m) ...
CONTACT_HEIGHT = 0.04
#: ... and its toe moves slower than this over it (m/s). A deliberate slide is faster.
CONTACT_SPEED = 2.0
#: Contacts and gaps shorter than this (s) are blips and are closed.
CONTACT_MIN_SECONDS = 0.1
#: Rises of the pelvis above its standing height lasting less than this (s) are flights.
FLIGHT_SECONDS = 0.8
#: Flights lower than this (m) are the predictor's noise, not jumps.
FLIGHT_MIN = 0.05
#: The pelvis follows the legs' standing height smoothly, over this many seconds (Gaussian),
#: never above it (:func:`_under`).
PELVIS_SMOOTHING = 0.1
#: Seconds over which a released foot eases from where it was held back onto its own motion.
RELEASE_SECONDS = 0.25
#: A plant ends, and the foot steps, once the foot's own path has moved this far (m) from
#: where it was planted: a foot that slides on and on takes steps instead.
STEP_LENGTH = 0.15
#: How long such a step takes (s), and how high it lifts the toe per metre it moves.
STEP_SECONDS = 0.3
STEP_HEIGHT = 0.3
STEP_MAX_LIFT = 0.1
#: A leg is never stretched further than this share of its length (a straight knee has no
#: bend plane, and a locked knee looks wrong).
REACH = 0.995

_SIDES = ("left", "right")
_LEG_JOINTS = [JOINT_INDEX[f"{side}_{part}"] for side in ("left", "right") for part in ("knee", "ankle", "foot")]
_CHAIN = {side: tuple(JOINT_INDEX[f"{side}_{part}"] for part in ("hip", "knee", "ankle", "foot"))
          for side in _SIDES}


def ground_motion(bones: np.ndarray, root: np.ndarray, *, fps: float, factor: int = 1,
                  fine: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The grounded motion: feet on the floor, planted feet held, the pelvis height from the legs.

    Every decision (the flights, the plants, where each toe is held, how far the pelvis bends
    down) is taken on the model-rate motion ``(bones, root)`` at ``fps``, and applied to its
    ``factor`` x upsampled ``fine`` motion (default: the motion itself, ``factor`` 1): so the
    grounded dance at the model frames is the same at every output rate.

    ``bones`` [shape=(n, 23, 3)] rigid unit directions, ``root`` [shape=(n, 3)]; ``fine`` the
    same at ``n * factor`` frames -> grounded ``(bones, root)`` at ``n * factor`` frames.
    """
    bones = np.asarray(bones, dtype=np.float64)
    if fine is None or factor == 1:
        return _ground(bones, root, fps=fps, factor=1, fine=(bones, root))
    out_bones, out_root = _ground(bones, root, fps=fps, factor=factor, fine=fine)
    # The model frames exactly as the model-rate dance has them (not merely to rounding).
    out_bones[::factor], out_root[::factor] = _ground(bones, root, fps=fps, factor=1, fine=(bones, root))
    return out_bones, out_root


def _ground(bones: np.ndarray, root: np.ndarray, *, fps: float, factor: int,
            fine: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ground_motion`'s steps: decided at the model rate, applied to ``fine``."""
    fine_bones, fine_root = np.array(fine[0], dtype=np.float64), np.array(fine[1], dtype=np.float64)
    grounded = pelvis_height(bones, root, fps=fps)
    flight = grounded[:, 1] - _standing(bones)
    joints = bones_to_joints(bones, grounded)
    contacts = foot_contacts(joints, fps=fps)
    own = {side: joints[:, _CHAIN[side][3]] for side in _SIDES}
    runs = plants(own, contacts, fps=fps)
    toes = {side: toe_targets(own[side], runs[side], fps=fps) for side in _SIDES}
    reached = reach(bones, grounded, {side: t[0] for side, t in toes.items()}, fps=fps)
    lift = _body_lift(bones, reached, fps=fps)
    fine_root[:, 1] = _standing(fine_bones) + _upsample(flight - (grounded[:, 1] - reached[:, 1]) + lift, factor)
    fine_joints = bones_to_joints(fine_bones, fine_root)
    fine_toes = {side: _fine_targets(fine_joints[:, _CHAIN[side][3]], joints[:, _CHAIN[side][3]], *toes[side],
                                     factor=factor) for side in _SIDES}
    for target in fine_toes.values():
        np.maximum(target[:, 1], 0.0, out=target[:, 1])  # a toe the lower pelvis would push through the floor bends its leg
    fine_bones = leg_ik(fine_bones, fine_root, fine_toes)
    lowest = bones_to_joints(fine_bones, fine_root)[..., 1].min(axis=-1)
    fine_root[:, 1] += np.maximum(0.0, -lowest)
    return fine_bones, fine_root


def _standing(bones: np.ndarray) -> np.ndarray:
    """The pelvis height that puts the lowest joint of the legs (knees, ankles, toes) on the
    floor, per frame: the dancer stands on its legs (a hand that dips lower is lifted by
    :func:`_body_lift`, smoothly, instead of jerking the whole body up)."""
    legs = bones_to_joints(bones, np.zeros(bones.shape[:-2] + (3,)))[..., _LEG_JOINTS, 1]
    return -legs.min(axis=-1)


def _body_lift(bones: np.ndarray, root: np.ndarray, *, fps: float) -> np.ndarray:
    """How far the body rises, per frame, so that no joint above the legs goes through the
    floor: the depth of the deepest one, spread by a running maximum over 0.2 s each way and a
    Gaussian over 0.1 s, so it rises before the hand reaches the floor and sinks after."""
    joints = bones_to_joints(bones, root)
    upper = np.delete(joints[..., 1], _LEG_JOINTS, axis=-1)
    need = np.maximum(0.0, -upper.min(axis=-1))
    width = max(1, int(round(0.2 * fps)))
    return gaussian_filter1d(maximum_filter1d(need, size=2 * width + 1), max(0.5, width / 2), mode="nearest")


def _upsample(x: np.ndarray, factor: int) -> np.ndarray:
    """Model-rate values linearly at ``factor`` x the rate (output frame ``factor * t`` is frame
    ``t``; the frames after the last hold it, as ``upsample`` does)."""
    if factor == 1:
        return np.asarray(x, dtype=np.float64)
    t = np.minimum(np.arange(len(x) * factor) / factor, len(x) - 1)
    x = np.asarray(x, dtype=np.float64)
    flat = x.reshape(len(x), -1)
    out = np.stack([np.interp(t, np.arange(len(x)), flat[:, i]) for i in range(flat.shape[1])], axis=-1)
    return out.reshape((len(t),) + x.shape[1:])


def _fine_targets(fine_toe: np.ndarray, toe: np.ndarray, targets: np.ndarray, held: np.ndarray, *,
                  factor: int) -> np.ndarray:
    """The toe targets at the output rate: the held point where a model-rate plant holds the
    toe (at a model frame, or on both sides of a frame between two); elsewhere the toe's own
    path, as the body finally carries it (``fine_toe``), plus the model-rate offset,
    interpolated. The same rule at every ``factor``, so a free foot is where it is at every
    output rate (a rule of its own at the model rate made the model frames pop)."""
    offset = _upsample(targets - toe, factor)
    out = fine_toe + offset
    n = len(toe)
    frame = np.arange(n * factor)
    lo = np.minimum(frame // factor, n - 1)
    hi = np.minimum(lo + 1, n - 1)
    between = held[hi] & np.all(targets[lo] == targets[hi], axis=-1)
    keep = held[lo] & ((frame % factor == 0) | between)
    out[keep] = targets[lo[keep]]
    return out


def pelvis_height(bones: np.ndarray, root: np.ndarray, *, fps: float, smooth: bool = True) -> np.ndarray:
    """``root`` with its height replaced by the legs' standing height plus the flights.

    The standing height puts the lowest joint on the floor. A flight is the part of the
    pelvis' own height above standing that a grey opening over :data:`FLIGHT_SECONDS` removes
    (a white top-hat: rises shorter than that), and only where the pelvis itself rises (its
    own top-hat), less :data:`FLIGHT_MIN`: a slow float or the legs tucking under a level
    pelvis are not flights. ``smooth`` follows the standing height smoothly from below
    (:func:`_under`), for a motion whose legs :func:`leg_ik` then bends; a recorded motion,
    whose legs nothing bends, keeps it as it is (``smooth=False``).
    """
    root = np.array(root, dtype=np.float64)
    standing = _standing(np.asarray(bones, dtype=np.float64))
    size = max(3, int(round(FLIGHT_SECONDS * fps)) | 1)
    clearance = root[:, 1] - standing
    rise = np.minimum(clearance - grey_opening(clearance, size=size),
                      root[:, 1] - grey_opening(root[:, 1], size=size))
    flight = np.maximum(0.0, np.minimum(rise, clearance) - FLIGHT_MIN)
    root[:, 1] = (_under(standing, frames=PELVIS_SMOOTHING * fps) if smooth else standing) + flight
    return root


def _under(height: np.ndarray, *, frames: float, rounds: int = 6) -> np.ndarray:
    """A smooth curve that never rises above ``height``: the Gaussian (of ``frames``) of the
    curve so far, capped by ``height``, ``rounds`` times. Where the legs' standing height jumps
    (a leg swung down straight in one frame) the pelvis bends into it instead of popping up,
    and the leg that would reach below the floor bends (:func:`leg_ik`)."""
    out = np.asarray(height, dtype=np.float64)
    for _ in range(rounds):
        out = np.minimum(height, gaussian_filter1d(out, frames, mode="nearest"))
    return out


def _close(mask: np.ndarray, frames: int) -> np.ndarray:
    """``mask`` with runs (of True, then of False) shorter than ``frames`` flipped."""
    out = mask.copy()
    for value in (False, True):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], (out == value).astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a < frames and a > 0 and b < len(out):
                out[a:b] = not value
    return out


def foot_contacts(joints: np.ndarray, *, fps: float) -> dict[str, np.ndarray]:
    """Per foot (``"left"``, ``"right"``), the frames where it is planted, ``(n,)`` bool.

    Planted: the lower of its ankle and toe is within :data:`CONTACT_HEIGHT` of the floor and
    its toe moves over the floor slower than :data:`CONTACT_SPEED` (both on the motion smoothed
    over 0.05 s); runs shorter than :data:`CONTACT_MIN_SECONDS` are closed.
    """
    smooth = gaussian_filter1d(np.asarray(joints, dtype=np.float64), 0.05 * fps, axis=0, mode="nearest")
    frames = max(1, int(round(CONTACT_MIN_SECONDS * fps)))
    out = {}
    for side in _SIDES:
        _, _, ankle, toe = _CHAIN[side]
        height = np.minimum(smooth[:, ankle, 1], smooth[:, toe, 1])
        speed = np.linalg.norm(np.gradient(smooth[:, toe, [0, 2]], axis=0), axis=-1) * fps
        out[side] = _close((height < CONTACT_HEIGHT) & (speed < CONTACT_SPEED), frames)
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _ease(n: int) -> np.ndarray:
    """Weights from 1 to 0 over ``n`` frames (smoothstep, excluding both ends)."""
    x = np.arange(1, n + 1) / (n + 1)
    return 1.0 - x * x * (3.0 - 2.0 * x)


def plants(toes: dict[str, np.ndarray], planted: dict[str, np.ndarray], *,
           fps: float) -> dict[str, list[tuple[int, int, bool]]]:
    """The plants of both feet, per foot ``[(first, end, stepped), ...]``.

    A plant is a run of ``planted`` frames. A foot whose own path has moved more than
    :data:`STEP_LENGTH` from where it was planted takes a step instead of sliding on: its plant
    ends, and :data:`STEP_SECONDS` later it is planted again (``stepped`` marks such plants).
    A foot steps only while the other foot is held, and a held foot stays held while the other
    steps: one foot always carries the body.
    """
    step = max(1, int(round(STEP_SECONDS * fps)))
    flat = {side: np.asarray(toes[side], dtype=np.float64)[:, [0, 2]] for side in _SIDES}
    out: dict[str, list[tuple[int, int, bool]]] = {side: [] for side in _SIDES}
    start: dict[str, int | None] = {side: None for side in _SIDES}
    stepped = {side: False for side in _SIDES}
    free_from = {side: 0 for side in _SIDES}  # a stepping foot is free until then
    n = len(flat["left"])
    for t in range(n + 1):
        for side, other in (("left", "right"), ("right", "left")):
            a = start[side]
            if a is not None:
                moved = float(np.linalg.norm(flat[side][min(t, n - 1)] - flat[side][a]))
                steps = moved > STEP_LENGTH and start[other] is not None
                carries = start[other] is None and t < free_from[other]  # the other foot is stepping
                if t == n or (not planted[side][t] and not carries) or steps:
                    out[side].append((a, max(t, a + 1), stepped[side]))
                    start[side], stepped[side] = None, bool(steps)
                    free_from[side] = t + step if steps else t
            elif t < n and t >= free_from[side] and planted[side][t]:
                start[side] = t
            elif t < n and t >= free_from[side]:
                stepped[side] = False
    return out


def toe_targets(toe: np.ndarray, runs: list[tuple[int, int, bool]], *,
                fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the toe should be, per frame: held in place while planted, its own path between.

    Each plant (:func:`plants`) holds the toe at its horizontal position when it landed, on the
    floor (y = 0). Between plants the target is the toe's own path plus an offset that eases
    from the last plant's (where it was held minus where it had moved to) to the next plant's
    (its drop to the floor) over at most :data:`RELEASE_SECONDS` from each end; a foot that
    steps from one plant to the next of a split (:func:`plants`) is lifted on an arc
    (:data:`STEP_HEIGHT` per metre moved); elsewhere its own path lifts it.

    ``toe`` [shape=(n, 3)], ``runs`` its :func:`plants` -> the targets [shape=(n, 3)] and the
    frames where the toe is held [shape=(n,)].
    """
    toe = np.asarray(toe, dtype=np.float64)
    offset = np.zeros_like(toe)
    held = np.zeros(len(toe), dtype=bool)
    for a, b, _ in runs:
        held[a:b] = True
        offset[a:b] = np.array([toe[a, 0], 0.0, toe[a, 2]]) - toe[a:b]
    release = max(1, int(round(RELEASE_SECONDS * fps)))
    gaps = [(runs[i - 1][1] if i else 0, runs[i][0] if i < len(runs) else len(toe)) for i in range(len(runs) + 1)]
    for i, (g0, g1) in enumerate(gaps):
        if g1 <= g0:
            continue
        before = offset[g0 - 1] if i > 0 else np.zeros(3)
        after = offset[g1] if i < len(runs) else np.zeros(3)
        n = g1 - g0
        k = min(release, n)
        w_before, w_after = np.zeros(n), np.zeros(n)
        w_before[:k] = _ease(k)
        w_after[n - k:] = _ease(k)[::-1]
        offset[g0:g1] = w_before[:, None] * before + w_after[:, None] * after
        if 0 < i < len(runs) and runs[i][2]:
            moved = np.linalg.norm(toe[g1, [0, 2]] - toe[g0 - 1, [0, 2]] - before[[0, 2]] + after[[0, 2]])
            offset[g0:g1, 1] += min(STEP_HEIGHT * moved, STEP_MAX_LIFT) * np.sin(np.pi * np.arange(1, n + 1) / (n + 1))
    return toe + offset, held


def _hips_and_lengths(bones: np.ndarray, root: np.ndarray, side: str) -> tuple[np.ndarray, float, float, float]:
    hip, knee, ankle, toe = _CHAIN[side]
    joints = bones_to_joints(bones, root)
    return joints[:, hip], REST_BONE_LENGTHS[knee - 1], REST_BONE_LENGTHS[ankle - 1], REST_BONE_LENGTHS[toe - 1]


def _ankle_targets(bones: np.ndarray, toes: np.ndarray, side: str) -> np.ndarray:
    """Ankle positions that put the toe on its target with the foot's own direction."""
    toe = _CHAIN[side][3]
    return toes - REST_BONE_LENGTHS[toe - 1] * bones[:, toe - 1]


def reach(bones: np.ndarray, root: np.ndarray, toes: dict[str, np.ndarray], *, fps: float) -> np.ndarray:
    """``root`` lowered, smoothly, where a leg cannot reach its ankle target from the hip.

    The drop each frame needs is the most either leg needs to bring its target within
    :data:`REACH` of its length; it is spread by a running maximum and a Gaussian over 0.1 s so
    the pelvis bends down into a long step instead of jolting.
    """
    root = np.array(root, dtype=np.float64)
    drop = np.zeros(len(root))
    for side in _SIDES:
        hips, thigh, shin, _ = _hips_and_lengths(bones, root, side)
        target = _ankle_targets(bones, toes[side], side)
        span = REACH * (thigh + shin)
        across = np.linalg.norm((target - hips)[:, [0, 2]], axis=-1)
        down = hips[:, 1] - target[:, 1]
        fits = across < span
        need = np.where(fits, down - np.sqrt(np.maximum(span ** 2 - across ** 2, 0.0)), 0.0)
        drop = np.maximum(drop, need)
    width = max(1, int(round(0.1 * fps)))
    drop = gaussian_filter1d(maximum_filter1d(np.maximum(drop, 0.0), size=2 * width + 1), width, mode="nearest")
    root[:, 1] -= drop
    return root


def leg_ik(bones: np.ndarray, root: np.ndarray, toes: dict[str, np.ndarray]) -> np.ndarray:
    """Bones with each leg's thigh and shin turned so the toe reaches its target.

    Analytic two-bone IK: the knee stays in the plane of hip, ankle target and the leg's own
    knee (the pole); a target beyond :data:`REACH` of the leg (or too close) is approached
    along the same line. The foot keeps its own direction, so the toe lands on the target
    whenever the ankle does. ``bones`` (n, 23, 3), ``root`` (n, 3), ``toes[side]`` (n, 3).
    """
    out = np.array(bones, dtype=np.float64)
    joints = bones_to_joints(out, root)
    for side in _SIDES:
        hip, knee, ankle, _ = _CHAIN[side]
        thigh, shin = REST_BONE_LENGTHS[knee - 1], REST_BONE_LENGTHS[ankle - 1]
        hips = joints[:, hip]
        target = _ankle_targets(out, toes[side], side) - hips
        dist = np.linalg.norm(target, axis=-1)
        along = target / np.maximum(dist, 1e-12)[:, None]
        dist = np.clip(dist, abs(thigh - shin) + 1e-6, REACH * (thigh + shin))
        pole = joints[:, knee] - hips
        pole = pole - np.sum(pole * along, axis=-1, keepdims=True) * along
        pole = _unit_or(pole, _fallback_pole(out, along))
        x = (thigh ** 2 - shin ** 2 + dist ** 2) / (2.0 * dist)
        r = np.sqrt(np.maximum(thigh ** 2 - x ** 2, 0.0))
        knee_at = x[:, None] * along + r[:, None] * pole
        out[:, knee - 1] = knee_at / thigh
        out[:, ankle - 1] = (dist[:, None] * along - knee_at) / shin
    return out


def _fallback_pole(bones: np.ndarray, along: np.ndarray) -> np.ndarray:
    """The body's forward (its left hip to right hip, crossed with up), off the leg's line: the
    way a knee bends when the leg's own knee lies on the line."""
    across = bones[:, JOINT_INDEX["left_hip"] - 1] - bones[:, JOINT_INDEX["right_hip"] - 1]
    forward = np.cross(across, np.array([0.0, 1.0, 0.0]))
    forward = forward - np.sum(forward * along, axis=-1, keepdims=True) * along
    return _unit_or(forward, np.cross(along, np.array([1.0, 0.0, 0.0])))


def _unit_or(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    fb = fallback / np.maximum(np.linalg.norm(fallback, axis=-1, keepdims=True), 1e-12)
    return np.where(norm > 1e-6, v / np.maximum(norm, 1e-12), fb)
