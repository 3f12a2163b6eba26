"""The dancer on the dance floor: travel that follows the feet, and a floor the path stays on.

numpy only; model-rate arrays. Shapes: n frames, 23 bones, 24 joints, y up, metres.

- :func:`feet_travel`: the pelvis' horizontal path from the stance foot. A dancer travels by
  pushing off a planted foot: while a foot is on the floor, the body moves by the opposite of
  that foot's motion relative to the pelvis. Measured on the real Dance-with-Melody test
  dancers, this path travels at 0.94x their true pelvis speed (docs/findings/travel.md), but
  only half as far from where they started: their feet also glide, so its slow part is
  doubled (``GLIDE_GAIN``).
- :func:`turn_on_floor`: the dancer turns as it travels: a slow turn drawn for the take, and
  a turn back towards its start once it travels outward beyond :data:`HOME_RADIUS`, so that
  dances head every way and come back instead of pressing against the floor's edge.
- :func:`stay_on_floor`: keeps any path on a round floor around its start, at its own speed.
- :func:`dancer_motion`: the three in order, as ``generate`` moves its dancer.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from .skeleton import JOINT_INDEX, bones_to_joints

__all__ = ["FLOOR_RADIUS", "FLOOR_SOFT_RADIUS", "GLIDE_GAIN", "GLIDE_SMOOTHING", "HOME_RADIUS", "HOME_TURN",
           "STANCE_SOFTNESS", "TRAVEL_SMOOTHING", "TRAVEL_SOURCES", "TURN_RATE", "TURN_SECONDS", "dancer_motion",
           "dancer_path", "feet_travel", "stay_on_floor", "take_turns", "turn_on_floor"]

#: Where ``generate`` takes the pelvis' horizontal travel from: the stance foot
#: (:func:`feet_travel`, the default) or the paper's trajectory predictor alone. Heights always
#: come from the predictor.
TRAVEL_SOURCES: tuple[str, ...] = ("feet", "predictor")

#: The dance floor around the dancer's starting point, metres: beyond ``FLOOR_SOFT_RADIUS`` an
#: outward step is turned progressively back (fully mirrored at ``FLOOR_RADIUS``). The real
#: Dance-with-Melody dancers stay within 4.0-6.3 m of where they start.
FLOOR_SOFT_RADIUS = 3.0
FLOOR_RADIUS = 4.5
#: Height difference of the feet (m) over which the stance passes from one foot to the other.
STANCE_SOFTNESS = 0.02
#: Gaussian smoothing of the feet's path, in frames (at the model's 10 fps: 0.1 s). The pelvis
#: is heavy: on the real DWM dancers this keeps 97 % of the path's length, and on the generated
#: legs it removes the sub-0.1 s jitter that is not travel (1.44x -> 1.03x the dancers' speed).
TRAVEL_SMOOTHING = 1.0
#: The glide: the feet's path with its slow part (a Gaussian of ``GLIDE_SMOOTHING`` frames, 1 s)
#: scaled by ``GLIDE_GAIN``. On 45 real 30 s windows of the Dance-with-Melody train and val
#: dancers the stance foot's path gets 0.46x as far from its start as the pelvis does (a
#: ballroom stance foot turns and slides); doubled, 0.88x, at 0.94x the path's speed, and closer
#: to the true path (rms 1.49 -> 1.33 m). docs/findings/travel.md.
GLIDE_SMOOTHING = 10.0
GLIDE_GAIN = 2.0

#: The take's own slow turn: a smooth random turning rate (rad/s; its standard deviation),
#: correlated over ``TURN_SECONDS``. Over half a minute a dance's heading wanders by about
#: +-180 degrees, so two takes of a song, and two songs, head different ways.
TURN_RATE = 0.2
TURN_SECONDS = 4.0
#: Beyond this distance from its start (m), a dancer whose steps lead more than ``HOME_CONE``
#: rad away from the way back turns towards its start, at up to ``HOME_TURN`` rad/s (full at
#: :data:`FLOOR_SOFT_RADIUS`): it turns before the edge and comes back across the floor, rather
#: than circling along the edge (docs/findings/grounding.md#the-common-heading).
HOME_RADIUS = 1.5
HOME_TURN = 1.2
HOME_CONE = np.pi / 6

_FEET = {side: [JOINT_INDEX[f"{side}_ankle"], JOINT_INDEX[f"{side}_foot"]] for side in ("left", "right")}


def dancer_motion(bones: np.ndarray, root: np.ndarray, *, travel: str = "feet", fps: float,
                  turns: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The dancer over the floor: its travel (:data:`TRAVEL_SOURCES`), turned as it goes
    (:func:`turn_on_floor`, with the take's ``turns``, rad/s per frame; none: only the turn
    back), and kept on the floor (:func:`stay_on_floor`).

    ``bones`` [shape=(n, 23, 3)], ``root`` [shape=(n, 3)] -> the turned bones and the path.
    """
    path = np.array(root, dtype=np.float64)
    if travel == "feet":
        path[:, [0, 2]] = feet_travel(bones, start=path[0, [0, 2]])
    turns = np.zeros(len(path)) if turns is None else np.asarray(turns, dtype=np.float64)[: len(path)]
    bones, path = turn_on_floor(bones, path, turns, fps=fps)
    return bones, stay_on_floor(path)


def take_turns(key: list[int], *, frames: int, fps: float) -> np.ndarray:
    """The take's turning rate (rad/s) per frame: Gaussian noise smoothed over
    :data:`TURN_SECONDS`, scaled to :data:`TURN_RATE`, drawn from ``key``
    (``windows.take_key`` plus its own label)."""
    noise = np.random.default_rng(key).standard_normal(frames + int(4 * TURN_SECONDS * fps))
    smooth = gaussian_filter1d(noise, TURN_SECONDS * fps / 2.0, mode="wrap")[:frames]
    sigma = 1.0 / np.sqrt(2.0 * np.sqrt(np.pi) * TURN_SECONDS * fps / 2.0)  # a smoothed unit noise's std
    return TURN_RATE * smooth / sigma


def _yaw(angle: np.ndarray) -> np.ndarray:
    """Rotations about the vertical (y) by ``angle`` rad, (n, 3, 3): +z turns towards +x."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0], out[..., 0, 2], out[..., 1, 1], out[..., 2, 0], out[..., 2, 2] = c, s, 1.0, -s, c
    return out


def turn_on_floor(bones: np.ndarray, root: np.ndarray, turns: np.ndarray, *,
                  fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The dance turned about the vertical as it travels, steering it back before the edge.

    The heading turns at ``turns`` (rad/s per frame), plus, while the dancer is beyond
    :data:`HOME_RADIUS` from its start and its step leads more than :data:`HOME_CONE` away from
    the way back, towards the start at up to :data:`HOME_TURN` (full at :data:`FLOOR_SOFT_RADIUS`). The whole body turns with its path
    (every bone and every step by the same angle), so its steps keep leading where it goes.
    The first frame is unchanged. ``bones`` (n, 23, 3), ``root`` (n, 3) -> the same.
    """
    root = np.asarray(root, dtype=np.float64)
    steps = np.diff(root[:, [0, 2]], axis=0)
    angle = np.zeros(len(root))
    out = root.copy()
    centre = root[0, [0, 2]]
    pos, phi = centre.copy(), 0.0
    for t, step in enumerate(steps, start=1):
        c, s = np.cos(phi), np.sin(phi)
        heading = np.array([c * step[0] + s * step[1], -s * step[0] + c * step[1]])
        offset = pos - centre
        r = float(np.hypot(*offset))
        rate = float(turns[t - 1])
        length = float(np.hypot(*heading))
        if r > HOME_RADIUS and length > 0.0 and float(heading @ -offset) < np.cos(HOME_CONE) * length * r:
            share = min(1.0, (r - HOME_RADIUS) / max(FLOOR_SOFT_RADIUS - HOME_RADIUS, 1e-9))
            inward = heading[1] * -offset[0] - heading[0] * -offset[1]  # > 0: turning left goes inward
            rate += HOME_TURN * share * (1.0 if inward >= 0 else -1.0)
        phi += rate / fps
        c, s = np.cos(phi), np.sin(phi)
        pos = pos + np.array([c * step[0] + s * step[1], -s * step[0] + c * step[1]])
        out[t, [0, 2]] = pos
        angle[t] = phi
    turned = np.einsum("nij,nkj->nki", _yaw(angle), np.asarray(bones, dtype=np.float64))
    return turned, out


def dancer_path(bones: np.ndarray, root: np.ndarray, *, travel: str = "feet") -> np.ndarray:
    """The pelvis path of a dance: its travel (:data:`TRAVEL_SOURCES`), kept on the floor.

    ``travel="feet"`` replaces the horizontal part of ``root`` with :func:`feet_travel` of the
    (final, rigid) ``bones``, from the same first position; ``"predictor"`` keeps it. Heights are
    kept either way. Then :func:`stay_on_floor`. (``travel`` is checked where it enters,
    ``inputs.check_take_options``.)

    ``bones`` [shape=(n, 23, 3)], ``root`` [shape=(n, 3)] -> [shape=(n, 3)].
    """
    path = np.array(root, dtype=np.float64)
    if travel == "feet":
        path[:, [0, 2]] = feet_travel(bones, start=path[0, [0, 2]])
    return stay_on_floor(path)


def feet_travel(bones: np.ndarray, *, start: np.ndarray | None = None,
                smoothing: float = TRAVEL_SMOOTHING, glide: float = GLIDE_GAIN) -> np.ndarray:
    """Horizontal pelvis path (x, z) that keeps the stance foot where it stands.

    Each foot is the mean of its ankle and toe joints. The stance weight of the left foot is
    a logistic function of how much lower it is than the right (:data:`STANCE_SOFTNESS`), so
    the lower foot carries the body and both share it while level. The pelvis' step is minus
    the weighted step of the feet relative to the pelvis. The path is then smoothed with a
    Gaussian of ``smoothing`` frames (:data:`TRAVEL_SMOOTHING`; 0 = none), its slow part (over
    :data:`GLIDE_SMOOTHING` frames) is scaled by ``glide`` (:data:`GLIDE_GAIN`; 1 = the stance
    foot alone), and it starts at ``start``.

    Parameters
    ----------
    bones : np.ndarray [shape=(n, 23, 3)] unit bone directions.
    start : np.ndarray [shape=(2,)], optional
        x, z of the first frame (default 0, 0).

    Returns
    -------
    np.ndarray [shape=(n, 2)]
    """
    rel = bones_to_joints(np.asarray(bones, dtype=np.float64), np.zeros(bones.shape[:-2] + (3,)))
    left, right = rel[:, _FEET["left"]].mean(axis=1), rel[:, _FEET["right"]].mean(axis=1)
    lower = np.clip((right[:, 1] - left[:, 1]) / STANCE_SOFTNESS, -50.0, 50.0)
    w = 1.0 / (1.0 + np.exp(-lower))  # stance weight of the left foot
    w = 0.5 * (w[1:] + w[:-1])[:, None]  # over each step
    steps = -(w * np.diff(left[:, [0, 2]], axis=0) + (1.0 - w) * np.diff(right[:, [0, 2]], axis=0))
    path = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    if smoothing > 0:
        path = gaussian_filter1d(path, smoothing, axis=0, mode="nearest")
    if glide != 1.0:
        slow = gaussian_filter1d(path, GLIDE_SMOOTHING, axis=0, mode="nearest")
        path = path + (glide - 1.0) * (slow - slow[0])
    origin = np.zeros(2) if start is None else np.asarray(start, dtype=np.float64)
    return origin + path - path[0]


def stay_on_floor(root: np.ndarray, *, soft: float = FLOOR_SOFT_RADIUS,
                  radius: float = FLOOR_RADIUS) -> np.ndarray:
    """Keep a pelvis path on a round floor around its start, at its own speed.

    Nothing in the networks knows the room, and a small steady drift per window adds up over a
    long song (79 m after 10 minutes before this). Each horizontal step that leads outward
    beyond ``soft`` metres from the start is turned back towards the inside, by a share that
    grows from nothing at ``soft`` to a full mirror image at ``radius``, and keeps its length:
    the dancer curves along the edge of the floor, at the same speed, and never gets further
    than ``radius`` plus one step. Steps inside the floor, heights and the first frame are
    unchanged.

    ``root`` [shape=(n, 3)] -> [shape=(n, 3)].
    """
    root = np.asarray(root, dtype=np.float64)
    out = root.copy()
    steps = np.diff(root[:, [0, 2]], axis=0)
    center = root[0, [0, 2]]
    pos = center.copy()
    for t, step in enumerate(steps, start=1):
        offset = pos - center
        r = float(np.hypot(*offset))
        if r > soft and float(step @ offset) > 0.0:
            normal = offset / r
            share = min(1.0, (r - soft) / max(radius - soft, 1e-9))
            turned = step - 2.0 * share * (step @ normal) * normal
            length = float(np.hypot(*turned))
            if length > 1e-12:
                step = turned * (np.hypot(*step) / length)
        pos = pos + step
        out[t, [0, 2]] = pos
    return out
