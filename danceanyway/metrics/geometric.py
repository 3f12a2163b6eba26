"""Geometric (Müller-style) features: 32 booleans averaged over frames 1..T-1.

The AIST++ API definition (fixed 2021 version, the same as Bailando's ``manual_new``), y-up.
Helpers, evaluated at frame t (and t-1 for velocities), thresholds in metres or metres/second:

- ``plane(a, b, c, p, t)``: signed distance of p from the plane through a, b, c with normal
  (c-a) x (b-a), > t;
- ``nplane(n1, n2, a, p, t)``: (p - a) . (n2 - n1) / |n2 - n1| > t;
- ``angle(j1, j2, k1, k2, (lo, hi))``: angle in degrees between j2-j1 and k2-k1, strictly inside;
- ``move(j1, j2, j3, j4, t)``: velocity of j3 relative to j1 along unit(j2 - j1), > t (j4 unused);
- ``nmove(j1, j2, j3, j4, t)``: velocity of j4 relative to j1 along the unit normal
  (j3 - j1) x (j2 - j1), > t;
- ``fast(j, t)``: |p[t] - p[t-1]| / dt > t.

Velocities use dt = 1/120 s whatever the frame rate: a quirk of the reference kept so numbers
match published tables. Degenerate geometry (a zero-length normal or direction) gives NaN in the
reference, which compares false; the vectorised code does the same. Constant points: ``zero``,
``y_unit``, ``minus_y_unit`` and ``y_min`` = (0, lowest joint height in the frame, 0).

Shape legend: T frames, n = T - 1 evaluated frames.
"""

from __future__ import annotations

import numpy as np

from ..skeleton import HIP_WIDTH, HUMERUS_LENGTH, JOINT_INDEX, SHOULDER_WIDTH
from ..motion import SMPL_FPS, check_fps, check_joints

# the reference's velocity frame time, independent of the motion's frame rate
GEOMETRIC_DT = 1.0 / 120.0

# AIST++ API short names -> SMPL joint index
_J = {
    "root": JOINT_INDEX["pelvis"], "lhip": JOINT_INDEX["left_hip"], "rhip": JOINT_INDEX["right_hip"],
    "belly": JOINT_INDEX["spine1"], "lknee": JOINT_INDEX["left_knee"],
    "rknee": JOINT_INDEX["right_knee"], "lankle": JOINT_INDEX["left_ankle"],
    "rankle": JOINT_INDEX["right_ankle"], "chest": JOINT_INDEX["spine3"],
    "ltoes": JOINT_INDEX["left_foot"], "rtoes": JOINT_INDEX["right_foot"],
    "neck": JOINT_INDEX["neck"], "lshoulder": JOINT_INDEX["left_shoulder"],
    "rshoulder": JOINT_INDEX["right_shoulder"], "lelbow": JOINT_INDEX["left_elbow"],
    "relbow": JOINT_INDEX["right_elbow"], "lwrist": JOINT_INDEX["left_wrist"],
    "rwrist": JOINT_INDEX["right_wrist"],
}

FEATURE_NAMES: tuple[str, ...] = (
    "nmove(neck,rhip,lhip,rwrist)", "nmove(neck,lhip,rhip,lwrist)",
    "nplane(chest,neck,neck,rwrist)", "nplane(chest,neck,neck,lwrist)",
    "move(belly,chest,chest,rwrist)", "move(belly,chest,chest,lwrist)",
    "angle(relbow,rshoulder,relbow,rwrist)", "angle(lelbow,lshoulder,lelbow,lwrist)",
    "nplane(lshoulder,rshoulder,lwrist,rwrist)", "move(lwrist,rwrist,rwrist,lwrist)",
    "move(rwrist,root,lwrist,root)", "move(lwrist,root,rwrist,root)",
    "fast(rwrist)", "fast(lwrist)",
    "plane(root,lhip,ltoes,rankle)", "plane(root,rhip,rtoes,lankle)",
    "nplane(zero,y_unit,y_min,rankle)", "nplane(zero,y_unit,y_min,lankle)",
    "nplane(lhip,rhip,lankle,rankle)",
    "angle(rknee,rhip,rknee,rankle)", "angle(lknee,lhip,lknee,lankle)",
    "fast(rankle)", "fast(lankle)",
    "angle(neck,root,rshoulder,relbow)", "angle(neck,root,lshoulder,lelbow)",
    "angle(neck,root,rhip,rknee)", "angle(neck,root,lhip,lknee)",
    "plane(rankle,neck,lankle,root)", "angle(neck,root,zero,y_unit)",
    "nplane(zero,minus_y_unit,y_min,rwrist)", "nplane(zero,minus_y_unit,y_min,lwrist)",
    "fast(root)",
)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...c,...c->...", a, b)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a, axis=-1)


class _Frames:
    """Positions of named joints at frames 1..T-1 (``cur``) and 0..T-2 (``prev``)."""

    def __init__(self, joints: np.ndarray) -> None:
        self.cur = joints[1:]
        self.prev = joints[:-1]
        n = self.cur.shape[0]
        y_min = np.zeros((n, 3))
        y_min[:, 1] = self.cur[..., 1].min(axis=-1)
        self.const = {
            "zero": np.zeros((n, 3)),
            "y_unit": np.broadcast_to(np.array([0.0, 1.0, 0.0]), (n, 3)),
            "minus_y_unit": np.broadcast_to(np.array([0.0, -1.0, 0.0]), (n, 3)),
            "y_min": y_min,
        }

    def pos(self, name: str) -> np.ndarray:
        if name in self.const:
            return self.const[name]
        return self.cur[:, _J[name]]

    def prev_pos(self, name: str) -> np.ndarray:
        return self.prev[:, _J[name]]

    # --- the six helpers; each returns (n,) bool
    def plane(self, a: str, b: str, c: str, p: str, t: float) -> np.ndarray:
        pa, pb, pc, pp = (self.pos(x) for x in (a, b, c, p))
        normal = np.cross(pc - pa, pb - pa)
        return _dot(normal, pp - pa) / _norm(normal) > t

    def nplane(self, n1: str, n2: str, a: str, p: str, t: float) -> np.ndarray:
        normal = self.pos(n2) - self.pos(n1)
        return _dot(normal, self.pos(p) - self.pos(a)) / _norm(normal) > t

    def angle(self, j1: str, j2: str, k1: str, k2: str, lo: float, hi: float) -> np.ndarray:
        u = self.pos(j2) - self.pos(j1)
        v = self.pos(k2) - self.pos(k1)
        # no clipping: the reference's arccos gives NaN just outside [-1, 1], which is false
        deg = np.degrees(np.arccos(_dot(u, v) / (_norm(u) * _norm(v))))
        return (deg > lo) & (deg < hi)

    def move(self, j1: str, j2: str, j3: str, j4: str, t: float) -> np.ndarray:
        del j4  # unused by the reference as well
        vel = (self.pos(j3) - self.pos(j1)) - (self.prev_pos(j3) - self.prev_pos(j1))
        direction = self.pos(j2) - self.pos(j1)
        return _dot(vel, direction) / _norm(direction) / GEOMETRIC_DT > t

    def nmove(self, j1: str, j2: str, j3: str, j4: str, t: float) -> np.ndarray:
        vel = (self.pos(j4) - self.pos(j1)) - (self.prev_pos(j4) - self.prev_pos(j1))
        direction = np.cross(self.pos(j3) - self.pos(j1), self.pos(j2) - self.pos(j1))
        return _dot(vel, direction) / _norm(direction) / GEOMETRIC_DT > t

    def fast(self, j: str, t: float) -> np.ndarray:
        return _norm(self.pos(j) - self.prev_pos(j)) / GEOMETRIC_DT > t


# The 32 features in the reference's order: (test, joints, thresholds). A threshold is
# (factor, length): factor x the skeleton length named (hl humerus, sw shoulder width, hw hip
# width), or a plain number (degrees) when the length is None.
_FEATURES: tuple[tuple[str, tuple[str, ...], tuple[tuple[float, str | None], ...]], ...] = (
    ("nmove", ("neck", "rhip", "lhip", "rwrist"), ((1.8, "hl"),)),
    ("nmove", ("neck", "lhip", "rhip", "lwrist"), ((1.8, "hl"),)),
    ("nplane", ("chest", "neck", "neck", "rwrist"), ((0.2, "hl"),)),
    ("nplane", ("chest", "neck", "neck", "lwrist"), ((0.2, "hl"),)),
    ("move", ("belly", "chest", "chest", "rwrist"), ((1.8, "hl"),)),
    ("move", ("belly", "chest", "chest", "lwrist"), ((1.8, "hl"),)),
    ("angle", ("relbow", "rshoulder", "relbow", "rwrist"), ((0, None), (110, None))),
    ("angle", ("lelbow", "lshoulder", "lelbow", "lwrist"), ((0, None), (110, None))),
    ("nplane", ("lshoulder", "rshoulder", "lwrist", "rwrist"), ((2.5, "sw"),)),
    ("move", ("lwrist", "rwrist", "rwrist", "lwrist"), ((1.4, "hl"),)),
    ("move", ("rwrist", "root", "lwrist", "root"), ((1.4, "hl"),)),
    ("move", ("lwrist", "root", "rwrist", "root"), ((1.4, "hl"),)),
    ("fast", ("rwrist",), ((2.5, "hl"),)),
    ("fast", ("lwrist",), ((2.5, "hl"),)),
    ("plane", ("root", "lhip", "ltoes", "rankle"), ((0.38, "hl"),)),
    ("plane", ("root", "rhip", "rtoes", "lankle"), ((0.38, "hl"),)),
    ("nplane", ("zero", "y_unit", "y_min", "rankle"), ((1.2, "hl"),)),
    ("nplane", ("zero", "y_unit", "y_min", "lankle"), ((1.2, "hl"),)),
    ("nplane", ("lhip", "rhip", "lankle", "rankle"), ((2.1, "hw"),)),
    ("angle", ("rknee", "rhip", "rknee", "rankle"), ((0, None), (110, None))),
    ("angle", ("lknee", "lhip", "lknee", "lankle"), ((0, None), (110, None))),
    ("fast", ("rankle",), ((2.5, "hl"),)),
    ("fast", ("lankle",), ((2.5, "hl"),)),
    ("angle", ("neck", "root", "rshoulder", "relbow"), ((25, None), (180, None))),
    ("angle", ("neck", "root", "lshoulder", "lelbow"), ((25, None), (180, None))),
    ("angle", ("neck", "root", "rhip", "rknee"), ((50, None), (180, None))),
    ("angle", ("neck", "root", "lhip", "lknee"), ((50, None), (180, None))),
    ("plane", ("rankle", "neck", "lankle", "root"), ((0.5, "hl"),)),
    ("angle", ("neck", "root", "zero", "y_unit"), ((70, None), (110, None))),
    ("nplane", ("zero", "minus_y_unit", "y_min", "rwrist"), ((-1.2, "hl"),)),
    ("nplane", ("zero", "minus_y_unit", "y_min", "lwrist"), ((-1.2, "hl"),)),
    ("fast", ("root",), ((2.3, "hl"),)),
)


def geometric_frame_features(joints: np.ndarray) -> np.ndarray:
    """Per-frame boolean geometric features.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, 24, 3)]
        Joint positions, metres, y-up, T >= 2.

    Returns
    -------
    np.ndarray [shape=(T-1, 32)] bool
        Row r is frame r + 1; columns in the order of :data:`FEATURE_NAMES`.
    """
    p = check_joints(joints, min_frames=2)
    lengths = {"hl": HUMERUS_LENGTH, "sw": SHOULDER_WIDTH, "hw": HIP_WIDTH}
    f = _Frames(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        cols = [getattr(f, kind)(*joints, *(factor * (lengths[unit] if unit else 1.0)
                                            for factor, unit in thresholds))
                for kind, joints, thresholds in _FEATURES]
    return np.stack(cols, axis=-1)


def geometric_features(joints: np.ndarray, *, fps: float = SMPL_FPS) -> np.ndarray:
    """Geometric feature vector of one motion: each boolean's mean over frames 1..T-1.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, 24, 3)]
        Joint positions, metres, y-up, T >= 2.
    fps : float
        Frame rate of ``joints``. Validated but, as in the reference, not used: velocities
        are always measured with dt = 1/120 s.

    Returns
    -------
    np.ndarray [shape=(32,)] float64
        Fractions in [0, 1], order of :data:`FEATURE_NAMES`.
    """
    check_fps(fps)
    return geometric_frame_features(joints).mean(axis=0, dtype=np.float64)
