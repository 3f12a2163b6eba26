"""Procedural choreography: SMPL poses at 60 fps whose accents land on given beat times.

A dance is a chain of named moves from a fixed vocabulary (:data:`MOVES`). Every move is a list
of keyframes placed at beat phases (mostly whole beats), each keyframe a *pose spec*: joint
angles for legs, spine and pelvis, and target directions for the upper arm and forearm. Pose
specs become local axis-angle rotations, frames in between are quaternion slerps with a
cosine ease, so each joint comes to rest exactly on a key - on the beat - and moves fastest
between beats: the kinetic speed has its minima, the body its "hits", on the music's beats.
A per-beat knee bounce (deepest on the beat) is layered on top, then the root height is set
so the lowest foot joint touches the floor (y = 0) except during jumps.

Shape legend: n frames (60 fps), j = 24 joints, nb beats.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..skeleton import (
    SMPL_FPS,
    JOINT_INDEX,
    REST_OFFSETS,
    axis_angle_to_matrix,
    axis_angle_to_quat,
    forward_kinematics,
    matrix_to_axis_angle,
    quat_mul,
    quat_to_axis_angle,
    rotation_between,
)

FPS = SMPL_FPS  # like AIST++
GENRES: tuple[str, ...] = ("gBR", "gPO", "gLO", "gMH", "gLH", "gHO", "gWA", "gKR", "gJS", "gJB")
FOOT_JOINTS = (7, 8, 10, 11)  # ankles and toes: the joints that may touch the floor
ARENA_RADIUS = 1.5  # metres: steps that would leave this disc are reversed
GRAVITY = 9.81
MAX_JUMP_HEIGHT = 0.35

_J = JOINT_INDEX
_SPINE_SHARE = ((_J["spine1"], 0.4), (_J["spine2"], 0.3), (_J["spine3"], 0.3))

# Arm targets for the LEFT arm in the chest frame (+x out to the left, +y up, +z forward):
# (upper-arm direction, forearm direction). The right arm mirrors x.
ARM_POSES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "down": ((0.22, -1.0, 0.05), (0.12, -1.0, 0.22)),
    "relaxed": ((0.3, -1.0, 0.1), (0.1, -0.7, 0.7)),
    "hip": ((0.7, -0.8, -0.25), (-0.6, -0.5, 0.35)),
    "up": ((0.3, 1.0, 0.05), (0.1, 1.0, 0.1)),
    "out": ((1.0, 0.05, 0.0), (1.0, 0.1, 0.05)),
    "out_up": ((1.0, 0.9, 0.0), (0.8, 1.0, 0.1)),
    "forward": ((0.12, -0.05, 1.0), (0.05, 0.0, 1.0)),
    "guard": ((0.35, -0.8, 0.3), (0.1, 0.3, 1.0)),
    "pump_high": ((0.4, 1.0, 0.15), (0.1, 1.0, 0.0)),
    "chest": ((0.5, -0.7, 0.3), (-0.6, 0.45, 0.65)),
    "clap_open": ((0.55, -0.5, 0.7), (0.5, 0.1, 1.0)),
    "clap": ((0.3, -0.55, 0.75), (-0.9, 0.2, 0.5)),
    "wave_up": ((1.0, 0.25, 0.0), (0.35, 1.0, 0.1)),
    "wave_down": ((1.0, 0.0, 0.1), (1.0, -0.5, 0.1)),
    "point": ((0.4, 0.75, 0.7), (0.4, 0.75, 0.7)),
    "point_fwd": ((0.3, -0.1, 1.0), (0.25, 0.1, 1.0)),
    "swing_fwd": ((0.15, -0.9, 0.6), (0.0, -0.2, 1.0)),
    "swing_back": ((0.15, -1.0, -0.5), (0.1, -1.0, -0.3)),
    "back": ((0.3, -0.9, -0.6), (0.2, -0.8, -0.7)),
}

# Leg spec: (hip flexion forward, hip abduction outward, knee flexion) in degrees. The ankle is
# set so the sole stays level (ankle = flexion - knee) plus an optional toe point.
_STAND = (2.0, 3.0, 6.0)
KNEE_RANGE = (0.0, 140.0)
HIP_FLEX_RANGE = (-30.0, 100.0)
HIP_ABD_RANGE = (-15.0, 50.0)


@dataclass(frozen=True)
class Key:
    """One keyframe of a move, written for the lead side = left (mirrored for right).

    Attributes
    ----------
    phase : float
        Beats after the start of the move.
    arm_l, arm_r : str
        Names in :data:`ARM_POSES`.
    leg_l, leg_r : (flexion, abduction, knee) degrees.
    toe_l, toe_r : float
        Extra plantar flexion of the ankle (degrees, pointing the toes).
    spine : (bend forward, side bend to the right, twist to the left) degrees, spread over the
        three spine joints.
    pelvis : (tilt forward, roll) degrees.
    nod : float
        Neck flexion, degrees.
    shrug : float
        Collar elevation of both shoulders, degrees.
    step : (dx, dz) metres
        Root displacement in the body frame (+x left, +z forward) reached at this key.
    yaw : float
        Turn in degrees (counter-clockwise seen from above) reached at this key.
    air : bool
        The dancer is airborne between the previous key and this one.
    """

    phase: float
    arm_l: str = "relaxed"
    arm_r: str = "relaxed"
    leg_l: tuple[float, float, float] = _STAND
    leg_r: tuple[float, float, float] = _STAND
    toe_l: float = 0.0
    toe_r: float = 0.0
    spine: tuple[float, float, float] = (3.0, 0.0, 0.0)
    pelvis: tuple[float, float] = (0.0, 0.0)
    nod: float = 0.0
    shrug: float = 0.0
    step: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    air: bool = False

    def mirrored(self) -> "Key":
        """The same key with left and right exchanged (reflection through the x = 0 plane)."""
        return Key(
            phase=self.phase, arm_l=self.arm_r, arm_r=self.arm_l, leg_l=self.leg_r, leg_r=self.leg_l,
            toe_l=self.toe_r, toe_r=self.toe_l, spine=(self.spine[0], -self.spine[1], -self.spine[2]),
            pelvis=(self.pelvis[0], -self.pelvis[1]), nod=self.nod, shrug=self.shrug,
            step=(-self.step[0], self.step[1]), yaw=-self.yaw, air=self.air,
        )

    def scaled(self, amp: float) -> "Key":
        """Angles and steps scaled by ``amp`` (arms keep their targets: they are directions)."""
        def s3(v: tuple[float, float, float]) -> tuple[float, float, float]:
            return (v[0] * amp, v[1] * amp, v[2] * amp)
        return Key(
            phase=self.phase, arm_l=self.arm_l, arm_r=self.arm_r, leg_l=s3(self.leg_l), leg_r=s3(self.leg_r),
            toe_l=self.toe_l * amp, toe_r=self.toe_r * amp, spine=s3(self.spine),
            pelvis=(self.pelvis[0] * amp, self.pelvis[1] * amp), nod=self.nod * amp,
            shrug=self.shrug * amp, step=(self.step[0] * amp, self.step[1] * amp), yaw=self.yaw, air=self.air,
        )


@dataclass(frozen=True)
class Move:
    """A named move: ``beats`` long, keys at phases in ``[0, beats)``; the next move starts at ``beats``."""

    name: str
    beats: int
    keys: tuple[Key, ...]
    energy: float  # 0..1, how athletic; high-energy genres favour high-energy moves


def _leg(flex: float, abd: float, knee: float) -> tuple[float, float, float]:
    return (flex, abd, knee)


_BENT = _leg(20.0, 5.0, 40.0)
_SQUAT = _leg(45.0, 12.0, 90.0)
_CROUCH = _leg(35.0, 6.0, 70.0)

MOVES: dict[str, Move] = {m.name: m for m in (
    Move("step_touch", 2, (
        Key(0, arm_l="chest", arm_r="swing_back", leg_l=_leg(5, 6, 15), leg_r=_leg(8, -2, 22), toe_r=20,
            spine=(5, -4, 10), step=(0.18, 0.0)),
        Key(1, arm_l="swing_back", arm_r="chest", leg_l=_leg(8, -2, 22), leg_r=_leg(5, 6, 15), toe_l=20,
            spine=(5, 4, -10), step=(-0.18, 0.0)),
    ), energy=0.3),
    Move("side_step", 2, (
        Key(0, arm_l="out", arm_r="out", leg_l=_leg(8, 14, 25), leg_r=_leg(8, 14, 25), step=(0.22, 0.0)),
        Key(1, arm_l="relaxed", arm_r="relaxed", leg_l=_BENT, leg_r=_BENT, step=(0.1, 0.0)),
    ), energy=0.4),
    Move("squat_bounce", 2, (
        Key(0, arm_l="forward", arm_r="forward", leg_l=_SQUAT, leg_r=_SQUAT, spine=(25, 0, 0), nod=-10),
        Key(1, arm_l="down", arm_r="down", leg_l=_STAND, leg_r=_STAND),
    ), energy=0.6),
    Move("arm_wave", 2, (
        Key(0, arm_l="wave_up", arm_r="wave_down", leg_l=_BENT, leg_r=_BENT, spine=(2, -8, 0)),
        Key(1, arm_l="wave_down", arm_r="wave_up", leg_l=_BENT, leg_r=_BENT, spine=(2, 8, 0)),
    ), energy=0.3),
    Move("arm_pump", 2, (
        Key(0, arm_l="pump_high", arm_r="chest", leg_l=_BENT, leg_r=_BENT, spine=(-5, 5, 10), nod=-10),
        Key(1, arm_l="chest", arm_r="pump_high", leg_l=_BENT, leg_r=_BENT, spine=(-5, -5, -10), nod=-10),
    ), energy=0.6),
    Move("clap", 2, (
        Key(0, arm_l="clap", arm_r="clap", leg_l=_BENT, leg_r=_BENT, spine=(12, 0, 0), nod=15),
        Key(1, arm_l="clap_open", arm_r="clap_open", leg_l=_STAND, leg_r=_STAND, spine=(0, 0, 0)),
    ), energy=0.3),
    Move("turn", 2, (
        Key(0, arm_l="chest", arm_r="chest", leg_l=_leg(10, 3, 20), leg_r=_leg(10, 3, 20), toe_l=15,
            toe_r=15, yaw=180.0),
        Key(1, arm_l="out", arm_r="out", leg_l=_BENT, leg_r=_BENT, yaw=180.0),
    ), energy=0.6),
    Move("kick_front", 2, (
        Key(0, arm_l="out", arm_r="out", leg_l=_leg(75, 2, 10), leg_r=_leg(5, 2, 15), toe_l=35, spine=(-8, 0, 0)),
        Key(1, arm_l="guard", arm_r="guard", leg_l=_BENT, leg_r=_BENT),
    ), energy=0.8),
    Move("kick_side", 2, (
        Key(0, arm_l="out_up", arm_r="out", leg_l=_leg(10, 45, 5), leg_r=_leg(5, 2, 15), toe_l=30,
            spine=(0, 12, 0), pelvis=(0, -6)),
        Key(1, arm_l="relaxed", arm_r="relaxed", leg_l=_BENT, leg_r=_BENT),
    ), energy=0.8),
    Move("hip_sway", 2, (
        Key(0, arm_l="hip", arm_r="relaxed", leg_l=_leg(6, 10, 12), leg_r=_leg(10, -4, 28), spine=(2, -10, 6),
            pelvis=(0, 10), step=(0.05, 0.0)),
        Key(1, arm_l="relaxed", arm_r="hip", leg_l=_leg(10, -4, 28), leg_r=_leg(6, 10, 12), spine=(2, 10, -6),
            pelvis=(0, -10), step=(-0.05, 0.0)),
    ), energy=0.2),
    Move("shoulder_shrug", 2, (
        Key(0, arm_l="down", arm_r="down", leg_l=_BENT, leg_r=_BENT, shrug=25, nod=-12),
        Key(1, arm_l="relaxed", arm_r="relaxed", leg_l=_STAND, leg_r=_STAND, shrug=-5, nod=8),
    ), energy=0.2),
    Move("jump", 2, (
        Key(0, arm_l="back", arm_r="back", leg_l=_CROUCH, leg_r=_CROUCH, spine=(25, 0, 0)),
        Key(0.5, arm_l="up", arm_r="up", leg_l=_leg(5, 8, 10), leg_r=_leg(5, 8, 10), toe_l=30, toe_r=30,
            spine=(-5, 0, 0), air=True),
        Key(1, arm_l="forward", arm_r="forward", leg_l=_CROUCH, leg_r=_CROUCH, spine=(20, 0, 0), air=True),
    ), energy=1.0),
    Move("point", 2, (
        Key(0, arm_l="point", arm_r="hip", leg_l=_leg(5, 10, 10), leg_r=_BENT, spine=(-5, 8, 15), nod=-15),
        Key(1, arm_l="point_fwd", arm_r="hip", leg_l=_BENT, leg_r=_BENT, spine=(5, 0, -5)),
    ), energy=0.4),
    Move("body_roll", 2, (
        Key(0, arm_l="relaxed", arm_r="relaxed", leg_l=_leg(25, 6, 50), leg_r=_leg(25, 6, 50), spine=(35, 0, 0),
            pelvis=(10, 0), nod=20),
        Key(1, arm_l="down", arm_r="down", leg_l=_leg(5, 4, 10), leg_r=_leg(5, 4, 10), spine=(-15, 0, 0),
            pelvis=(-8, 0), nod=-15),
    ), energy=0.4),
    Move("march", 2, (
        Key(0, arm_l="swing_back", arm_r="swing_fwd", leg_l=_leg(65, 4, 80), leg_r=_leg(2, 3, 8), toe_l=20,
            step=(0.0, 0.12)),
        Key(1, arm_l="swing_fwd", arm_r="swing_back", leg_l=_leg(2, 3, 8), leg_r=_leg(65, 4, 80), toe_r=20,
            step=(0.0, 0.12)),
    ), energy=0.5),
    Move("groove", 2, (
        Key(0, arm_l="guard", arm_r="guard", leg_l=_leg(15, 6, 30), leg_r=_leg(15, 6, 30), spine=(10, 0, 8)),
        Key(1, arm_l="guard", arm_r="relaxed", leg_l=_BENT, leg_r=_BENT, spine=(4, 0, -8)),
    ), energy=0.3),
)}


@dataclass(frozen=True)
class GenreStyle:
    """How a genre dances: move preferences, amplitude, bounce depth and how far it travels."""

    weights: dict[str, float]
    amplitude: float = 1.0
    bounce: float = 10.0  # knee degrees of the on-beat bounce
    travel: float = 1.0  # step size multiplier


_BASE_WEIGHT = 0.15


def _style(amplitude: float, bounce: float, travel: float, **favourites: float) -> GenreStyle:
    weights = {name: _BASE_WEIGHT for name in MOVES}
    weights.update(favourites)
    return GenreStyle(weights=weights, amplitude=amplitude, bounce=bounce, travel=travel)


GENRE_STYLES: dict[str, GenreStyle] = {
    "gBR": _style(1.15, 14.0, 0.8, jump=2.0, kick_front=1.5, squat_bounce=1.5, turn=1.2, arm_pump=1.0),
    "gPO": _style(0.9, 6.0, 0.5, arm_wave=2.0, body_roll=1.5, point=1.5, shoulder_shrug=1.2, hip_sway=0.8),
    "gLO": _style(1.05, 10.0, 0.7, point=2.0, clap=1.5, arm_pump=1.2, kick_front=1.0, shoulder_shrug=1.0),
    "gMH": _style(1.0, 14.0, 1.0, step_touch=2.0, squat_bounce=1.2, arm_pump=1.2, groove=1.5, shoulder_shrug=1.0),
    "gLH": _style(1.0, 12.0, 1.0, body_roll=1.8, hip_sway=1.5, step_touch=1.2, point=1.2, groove=1.0),
    "gHO": _style(1.0, 16.0, 1.4, step_touch=1.8, side_step=1.8, march=1.5, kick_side=1.0, turn=1.0),
    "gWA": _style(1.1, 6.0, 0.5, arm_wave=2.0, point=1.8, arm_pump=1.5, clap=0.8),
    "gKR": _style(1.2, 16.0, 0.8, arm_pump=2.0, squat_bounce=1.8, jump=1.2, shoulder_shrug=1.2, groove=1.0),
    "gJS": _style(1.05, 8.0, 1.1, kick_front=1.5, turn=1.5, body_roll=1.2, point=1.2, hip_sway=1.2),
    "gJB": _style(0.95, 5.0, 1.0, turn=2.0, kick_side=1.8, arm_wave=1.5, hip_sway=1.2),
}


@dataclass
class SynthDance:
    """A generated dance.

    Attributes
    ----------
    poses : np.ndarray [shape=(n, 24, 3), float64]
        SMPL local axis-angle rotations (root = global orientation).
    pelvis : np.ndarray [shape=(n, 3), float64]
        Pelvis position in metres, y-up, floor at y = 0 (``forward_kinematics(poses, pelvis)``).
    fps : int
    genre : str
    moves : list of (name, start beat, mirrored)
        Start beats index ``beat_times`` (negative: grid beats before the first given one).
    """

    poses: np.ndarray
    pelvis: np.ndarray
    fps: int
    genre: str
    moves: list[tuple[str, int, bool]] = field(default_factory=list)


# --------------------------------------------------------------------------------------------
# Pose specs -> local rotations
# --------------------------------------------------------------------------------------------

def _rot(axis: str, deg: float | np.ndarray) -> np.ndarray:
    """Axis-angle (..., 3) of a rotation by ``deg`` degrees about the x, y or z axis."""
    deg = np.asarray(deg, dtype=np.float64)
    out = np.zeros(deg.shape + (3,))
    out[..., "xyz".index(axis)] = np.deg2rad(deg)
    return out


def _compose(*aas: np.ndarray) -> np.ndarray:
    """Axis-angle of R1 @ R2 @ ... (the last one is applied first)."""
    q = axis_angle_to_quat(aas[0])
    for aa in aas[1:]:
        q = quat_mul(q, axis_angle_to_quat(aa))
    return quat_to_axis_angle(q)


def _clip(v: float, lo_hi: tuple[float, float]) -> float:
    return float(np.clip(v, lo_hi[0], lo_hi[1]))


def key_to_pose(key: Key) -> np.ndarray:
    """Local SMPL axis-angle rotations (24, 3) of a key, yaw excluded (the caller adds it).

    Joint limits are applied here: knees bend only forwards (0..140 degrees), hips stay in
    -30..100 degrees of flexion and -15..50 of abduction; elbows follow from the arm targets,
    which are all within a human range.
    """
    pose = np.zeros((24, 3))
    pose[0] = _compose(_rot("x", key.pelvis[0]), _rot("z", key.pelvis[1]))
    bend, side, twist = key.spine
    for j, share in _SPINE_SHARE:
        pose[j] = _compose(_rot("y", twist * share), _rot("z", -side * share), _rot("x", bend * share))
    pose[_J["neck"]] = _rot("x", key.nod)
    for side_sign, hip, knee, ankle, leg, toe in (
        (1.0, _J["left_hip"], _J["left_knee"], _J["left_ankle"], key.leg_l, key.toe_l),
        (-1.0, _J["right_hip"], _J["right_knee"], _J["right_ankle"], key.leg_r, key.toe_r),
    ):
        flex = _clip(leg[0], HIP_FLEX_RANGE)
        abd = _clip(leg[1], HIP_ABD_RANGE)
        kn = _clip(leg[2], KNEE_RANGE)
        # +x rotation at the hip swings the thigh backwards, at the knee bends the shin back.
        pose[hip] = _compose(_rot("z", side_sign * abd), _rot("x", -flex))
        pose[knee] = _rot("x", kn)
        pose[ankle] = _rot("x", flex - kn + toe)
    collars = {1.0: _J["left_collar"], -1.0: _J["right_collar"]}
    for side_sign, arm, shoulder, elbow, wrist in (
        (1.0, key.arm_l, _J["left_shoulder"], _J["left_elbow"], _J["left_wrist"]),
        (-1.0, key.arm_r, _J["right_shoulder"], _J["right_elbow"], _J["right_wrist"]),
    ):
        upper, fore = (np.array(v, dtype=np.float64) * (side_sign, 1.0, 1.0) for v in ARM_POSES[arm])
        c = collars[side_sign]
        pose[c] = _rot("z", side_sign * key.shrug)
        r_collar = axis_angle_to_matrix(pose[c])
        r_sh = rotation_between(REST_OFFSETS[elbow], r_collar.T @ upper)
        pose[shoulder] = matrix_to_axis_angle(r_sh)
        pose[elbow] = matrix_to_axis_angle(rotation_between(REST_OFFSETS[wrist], (r_collar @ r_sh).T @ fore))
    return pose


# --------------------------------------------------------------------------------------------
# Choreography planning
# --------------------------------------------------------------------------------------------

def plan_moves(*, n_beats: int, genre: str, rng: np.random.Generator) -> list[tuple[str, bool]]:
    """Draw moves (name, mirrored) for ``n_beats`` beats from the genre's move preferences.

    Parameters
    ----------
    n_beats : int
        Beats to fill (the last move may run past the end).
    genre : str
        One of :data:`GENRES`.
    rng : np.random.Generator

    Returns
    -------
    list of (move name, mirrored)
    """
    style = _genre_style(genre)
    names = sorted(MOVES)
    p = np.array([style.weights[n] for n in names], dtype=np.float64)
    p /= p.sum()
    plan: list[tuple[str, bool]] = []
    beats = 0
    prev = None
    while beats < n_beats:
        name = names[int(rng.choice(len(names), p=p))]
        # Dancers repeat a move (often mirrored) more than chance, which also reads as phrasing.
        if prev is not None and rng.random() < 0.35:
            name = prev
        plan.append((name, bool(rng.random() < 0.5)))
        beats += MOVES[name].beats
        prev = name
    return plan


def _genre_style(genre: str) -> GenreStyle:
    if genre not in GENRE_STYLES:
        raise ConfigError(f"genre {genre!r}: expected one of {', '.join(GENRES)}")
    return GENRE_STYLES[genre]


def _slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Quaternion slerp (..., 4) along the shorter arc, weight ``w`` broadcast over (...)."""
    conj = q0 * np.array([1.0, -1.0, -1.0, -1.0])
    rel = quat_to_axis_angle(quat_mul(conj, q1))  # angle in [0, pi]: the shorter arc
    return quat_mul(q0, axis_angle_to_quat(rel * w[..., None]))


def _ease(u: np.ndarray) -> np.ndarray:
    """Cosine ease 0 -> 1 with zero velocity at both ends: joints settle exactly on the keys."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(u, 0.0, 1.0))


def generate_dance(*, beat_times: np.ndarray, n_frames: int, genre: str, rng: np.random.Generator,
                   fps: int = FPS) -> SynthDance:
    """Choreograph ``n_frames`` of dance at ``fps`` on the given beats.

    Parameters
    ----------
    beat_times : np.ndarray [shape=(nb,)]
        Beat times in seconds, sorted, at least 2 beats, roughly regular.
    n_frames : int
        Frames to produce, > 0.
    genre : str
        AIST++ genre code, one of :data:`GENRES`.
    rng : np.random.Generator
        All random choices; the same state gives the same dance.
    fps : int
        Frame rate, 60 like AIST++.

    Returns
    -------
    SynthDance
        ``poses (n, 24, 3)`` and ``pelvis (n, 3)``: keys on the beats, feet on the floor.
    """
    beat_times = np.asarray(beat_times, dtype=np.float64)
    if beat_times.ndim != 1 or len(beat_times) < 2 or np.any(np.diff(beat_times) <= 0):
        raise ConfigError(
            f"beat_times: expected >= 2 strictly increasing times, got shape {beat_times.shape}")
    if not (isinstance(n_frames, (int, np.integer)) and n_frames > 0):
        raise ConfigError(f"n_frames must be a positive int, got {n_frames!r}")
    style = _genre_style(genre)
    t = np.arange(n_frames) / fps
    grid, n_before = _beat_grid(beat_times, t)
    amp = style.amplitude * rng.uniform(0.85, 1.15)
    travel = style.travel * rng.uniform(0.7, 1.3)
    bounce = style.bounce * rng.uniform(0.7, 1.3)
    base_yaw = rng.uniform(-30.0, 30.0)
    kt, keys, moves = _keys_on_grid(grid, n_before, genre=genre, rng=rng, amp=amp, travel=travel)
    yaw, pos = _key_placements(keys, base_yaw=base_yaw)
    # Per frame between the surrounding keys.
    key_quats = axis_angle_to_quat(np.stack([key_to_pose(k) for k in keys]))  # (K, 24, 4)
    idx = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2)
    w = _ease((t - kt[idx]) / (kt[idx + 1] - kt[idx]))
    quats = _slerp(key_quats[idx], key_quats[idx + 1], np.broadcast_to(w[:, None], (n_frames, 24)))
    yaw_t = yaw[idx] + w * (yaw[idx + 1] - yaw[idx])
    xz = pos[idx] + w[:, None] * (pos[idx + 1] - pos[idx])
    air, grounded = _flights(keys, kt, t, idx)
    poses = _bounce(quats, beat_phase=np.interp(t, grid, np.arange(len(grid))), bounce=bounce,
                    grounded=grounded, yaw=yaw_t)
    # Root height: the lowest foot joint on the floor, plus the ballistic arc of flights.
    rel = forward_kinematics(poses, np.zeros((n_frames, 3)))
    height = -rel[:, FOOT_JOINTS, 1].min(axis=1)
    pelvis = np.stack([xz[:, 0], height + air, xz[:, 1]], axis=1)
    return SynthDance(poses=poses, pelvis=pelvis, fps=fps, genre=genre, moves=moves)


def _beat_grid(beat_times: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, int]:
    """The beats continued on the same grid before the first and after the last given beat, so
    every frame lies between two keys; and how many grid beats precede the first given one."""
    period = float(np.median(np.diff(beat_times)))
    n_before = int(np.ceil(beat_times[0] / period)) + 1
    n_after = int(np.ceil(max(0.0, t[-1] - beat_times[-1]) / period)) + 3
    grid = np.concatenate([
        beat_times[0] - period * np.arange(n_before, 0, -1), beat_times,
        beat_times[-1] + period * np.arange(1, n_after + 1),
    ])
    return grid, n_before


def _keys_on_grid(grid: np.ndarray, n_before: int, *, genre: str, rng: np.random.Generator,
                  amp: float, travel: float) -> tuple[np.ndarray, list[Key], list[tuple[str, int, bool]]]:
    """Key times and poses: the first beat holds a neutral stance, moves follow from the next."""
    plan = plan_moves(n_beats=len(grid), genre=genre, rng=rng)
    key_times: list[float] = [grid[0]]
    keys: list[Key] = [Key(0.0)]
    moves: list[tuple[str, int, bool]] = []
    beat = 1
    for name, mirrored in plan:
        move = MOVES[name]
        if beat >= len(grid) - 1:
            break
        moves.append((name, beat - n_before, mirrored))
        for key in move.keys:
            k = key.mirrored() if mirrored else key
            # Step length follows the genre's travel, not the pose amplitude.
            k = dataclasses.replace(k.scaled(amp), step=(k.step[0] * travel, k.step[1] * travel))
            pos = beat + key.phase
            i = int(np.floor(pos))
            if i + 1 >= len(grid):
                break
            key_times.append(grid[i] + (pos - i) * (grid[i + 1] - grid[i]))
            keys.append(k)
        beat += move.beats
    return np.array(key_times), keys, moves


def _key_placements(keys: list[Key], *, base_yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Root yaw and horizontal position at each key: turns accumulate; steps are taken in the
    body frame and reversed when they would leave the arena."""
    yaw = np.empty(len(keys))
    pos = np.zeros((len(keys), 2))
    yaw[0] = base_yaw
    for i, k in enumerate(keys[1:], start=1):
        yaw[i] = yaw[i - 1] + k.yaw
        a = np.deg2rad(yaw[i])
        step = np.array([np.cos(a) * k.step[0] + np.sin(a) * k.step[1],
                         -np.sin(a) * k.step[0] + np.cos(a) * k.step[1]])
        if np.linalg.norm(pos[i - 1] + step) > ARENA_RADIUS:
            step = -step
        pos[i] = pos[i - 1] + step
    return yaw, pos


def _flights(keys: list[Key], kt: np.ndarray, t: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Height of each frame's flight and how grounded it is (1 on the floor, 0 mid-flight).

    A flight is a run of airborne keys: takeoff at the last grounded key, landing at the run's end.
    """
    airborne = np.array([keys[i + 1].air for i in idx])
    air = np.zeros(len(t))
    grounded = np.ones(len(t))
    for i in np.unique(idx[airborne]):
        start = i
        while start > 0 and keys[start].air:
            start -= 1
        end = i + 1
        while end + 1 < len(keys) and keys[end + 1].air:
            end += 1
        t0, t1 = kt[start], kt[end]
        sel = (t >= t0) & (t <= t1)
        flight = t1 - t0
        h = min(MAX_JUMP_HEIGHT, GRAVITY * flight**2 / 8.0)
        s = 4.0 * ((t[sel] - t0) / flight) * (1.0 - (t[sel] - t0) / flight)
        air[sel] = h * s
        grounded[sel] = 1.0 - s
    return air, grounded


def _bounce(quats: np.ndarray, *, beat_phase: np.ndarray, bounce: float, grounded: np.ndarray,
            yaw: np.ndarray) -> np.ndarray:
    """The on-beat bounce (knees deepest on the beat; hip and ankle share the knee angle so the
    soles stay level) and the root yaw, as axis-angle poses (n, 24, 3)."""
    pulse = (0.5 + 0.5 * np.cos(2 * np.pi * beat_phase)) ** 2
    knee_add = bounce * pulse * grounded
    for hip, knee, ankle in ((1, 4, 7), (2, 5, 8)):
        quats[:, hip] = quat_mul(quats[:, hip], axis_angle_to_quat(_rot("x", -0.5 * knee_add)))
        quats[:, knee] = quat_mul(quats[:, knee], axis_angle_to_quat(_rot("x", knee_add)))
        quats[:, ankle] = quat_mul(quats[:, ankle], axis_angle_to_quat(_rot("x", -0.5 * knee_add)))
    quats[:, 0] = quat_mul(axis_angle_to_quat(_rot("y", yaw)), quats[:, 0])
    return quat_to_axis_angle(quats)

