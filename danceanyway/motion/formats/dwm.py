"""The Dance-with-Melody sequence folder as a motion source (Tang, Jia & Mao, ACM MM 2018).

Layout (as published)::

    DIR/DANCE_<G>_<N>/audio.mp3        the song
    DIR/DANCE_<G>_<N>/config.json      {"start_position": S, "end_position": E}, 25 fps frames
    DIR/DANCE_<G>_<N>/skeletons.json   {"length": n, "center": [[x,y,z]]*n,
                                        "skeletons": [[[x,y,z]]*23]*n}  (centimetres, y up)

Motion frame ``i`` plays at audio time ``(S + i) / 25`` s. Global marker position is
``center + skeletons``. ``G`` is the genre: C cha-cha, R rumba, T tango, W waltz.

The 23 markers are mapped to SMPL-24 joints by :func:`markers_to_joints`; the joints SMPL has
and the capture has not (spine1-3, neck, collars, hands) are constructed from the markers, and
the result is made rigid with SMPL's rest bone lengths by keeping only the bone directions
(docs/design/data.md, "Data: Dance with Melody"). The dataset (split, cache protocol) is
:mod:`danceanyway.data.dwm`.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import percentile_filter, uniform_filter1d

from ...errors import DatasetError, MotionFormatError
from ...io import read_json
from ...skeleton import JOINT_INDEX, REST_OFFSETS, bones_to_joints, joints_to_bones
from ...ground import pelvis_height
from ...upsample import resample_motion
from ..core import Motion
from . import MotionFormat

DWM_FPS = 25
NUM_MARKERS = 23
DWM_GENRES: dict[str, str] = {"C": "cha-cha", "R": "rumba", "T": "tango", "W": "waltz"}
SEQUENCE_RE = re.compile(r"^DANCE_([CRTW])_(\d+)$")
# `length` may differ from end - start: by up to 27 frames in 35 of the published files and by
# 56 in DANCE_T_5 (the capture ends early; frame i still plays at (S + i) / 25 s). More than 3 s
# means the file does not describe the song's span.
LENGTH_TOLERANCE = 3 * DWM_FPS
# The capture's vertical drifts by up to ~25 cm over a sequence (DANCE_W_5): the cache tracks
# the floor with a low percentile of the lowest joint over a long window (rises and falls of a
# waltz, ~1 s, survive it).
FLOOR_WINDOW_S = 8.0
FLOOR_PERCENTILE = 10
# Marker indices (README of the dataset, verified in docs/design/data.md). Side B is the dancer's
# left, side A the right: heel->toe gives "forward", and with y up the frame is right-handed
# only if B is on the left; in the waltz hold B's hand is the raised one (the leader's left).
HEAD_R, HEAD_L = 0, 1
LOWER_SPINE = 2
SHOULDER_R, ELBOW_R, WRIST_R = 3, 4, 6
SHOULDER_L, ELBOW_L, WRIST_L = 12, 13, 15
HIP_R, KNEE_R, ANKLE_R, TOE_R = 7, 8, 9, 11
HIP_L, KNEE_L, ANKLE_L, TOE_L = 16, 17, 18, 20


@dataclass(frozen=True)
class DwmSequence:
    """One Dance-with-Melody sequence as captured.

    Attributes
    ----------
    name : str
        Folder name, ``DANCE_<G>_<N>``.
    markers : np.ndarray [shape=(n, 23, 3), float64]
        Global marker positions in metres, y up.
    start_frame, end_frame : int
        ``start_position`` / ``end_position`` of config.json (25 fps frames into the song).
    audio : Path
        The song, ``audio.mp3``.
    """

    name: str
    markers: np.ndarray
    start_frame: int
    end_frame: int
    audio: Path

    @property
    def genre(self) -> str:
        return genre_of(self.name)

    @property
    def n_frames(self) -> int:
        return int(self.markers.shape[0])

    @property
    def music_start(self) -> float:
        """Audio time of motion frame 0, seconds."""
        return self.start_frame / DWM_FPS


def genre_of(name: str) -> str:
    match = SEQUENCE_RE.match(name)
    if match is None:
        raise DatasetError(f"{name}: not a Dance-with-Melody sequence name (DANCE_<C|R|T|W>_<N>)")
    return match.group(1)


def _read_json(path: Path, seq: str) -> Any:
    return read_json(path, what=path.name, missing=f"{path.name} not found ({path})", name=seq)


def _int_field(data: Any, key: str, path: Path, seq: str) -> int:
    value = data.get(key) if isinstance(data, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not abs(value) < 2**53 \
            or int(value) != value:  # NaN fails the bound too; 10**400 is not compared as a float
        raise DatasetError(f"{seq}: {path.name} needs an integer {key!r}, got {value!r}")
    return int(value)


def read_sequence(folder: str | os.PathLike) -> DwmSequence:
    """Read and check one ``DANCE_<G>_<N>`` folder.

    Raises
    ------
    DatasetError
        One line naming the sequence and the problem: a missing ``audio.mp3``, ``config.json``
        or ``skeletons.json``; invalid JSON; missing or ill-typed fields; a marker count other
        than 23; non-finite coordinates; a ``length`` that disagrees with the arrays or is far
        (more than 1 s) from ``end - start``.
    """
    folder = Path(folder)
    seq = folder.name
    if not folder.is_dir():
        raise DatasetError(f"{seq}: sequence folder not found ({folder})")
    audio = folder / "audio.mp3"
    if not audio.is_file():
        raise DatasetError(f"{seq}: audio.mp3 not found ({audio})")
    config_path, skel_path = folder / "config.json", folder / "skeletons.json"
    config = _read_json(config_path, seq)
    start = _int_field(config, "start_position", config_path, seq)
    end = _int_field(config, "end_position", config_path, seq)
    if start < 0 or end <= start:
        raise DatasetError(f"{seq}: config.json has start_position {start}, end_position {end}; "
                           f"expected 0 <= start < end")
    skel = _read_json(skel_path, seq)
    length = _int_field(skel, "length", skel_path, seq)
    try:
        center = np.asarray(skel.get("center"), dtype=np.float64)
        offsets = np.asarray(skel.get("skeletons"), dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{seq}: skeletons.json arrays are not numeric or ragged ({exc})") from None
    if offsets.ndim != 3 or offsets.shape[2] != 3:
        raise DatasetError(f"{seq}: skeletons.json 'skeletons' has shape {offsets.shape}, "
                           f"expected (length, {NUM_MARKERS}, 3)")
    if offsets.shape[1] != NUM_MARKERS:
        raise DatasetError(f"{seq}: skeletons.json has {offsets.shape[1]} markers per frame, "
                           f"expected {NUM_MARKERS}")
    if center.shape != (offsets.shape[0], 3):
        raise DatasetError(f"{seq}: skeletons.json 'center' has shape {center.shape}, "
                           f"expected ({offsets.shape[0]}, 3)")
    if offsets.shape[0] != length or length == 0:
        raise DatasetError(f"{seq}: skeletons.json says length {length} but holds "
                           f"{offsets.shape[0]} frames")
    if abs(length - (end - start)) > LENGTH_TOLERANCE:
        raise DatasetError(f"{seq}: length {length} is far from end - start = {end - start} "
                           f"frames (more than {LENGTH_TOLERANCE}); the motion and the song "
                           f"would not line up")
    markers = (center[:, None, :] + offsets) / 100.0
    if not np.isfinite(markers).all():
        bad = int(np.argmax(~np.isfinite(markers).all(axis=(1, 2))))
        raise DatasetError(f"{seq}: skeletons.json has non-finite coordinates (first at frame {bad})")
    return DwmSequence(name=seq, markers=markers, start_frame=start, end_frame=end, audio=audio)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def markers_to_joints(markers: np.ndarray) -> np.ndarray:
    """SMPL-24 joint positions from the 23 markers (metres, y up).

    Measured joints: hips, knees, ankles, feet (toe markers), shoulders, elbows, wrists, head
    (midpoint of the two head markers). Constructed joints:

    - pelvis: on the segment from the hip midpoint to the lower-spine marker, at the height of
      SMPL's pelvis above its hips (0.72 of the way), so it follows that marker's path;
    - neck: the shoulder midpoint, 5 cm further along the torso axis (pelvis -> shoulders);
    - spine1-3: on the pelvis -> neck segment at SMPL's rest fractions;
    - collars: 37 % of the way from the shoulder midpoint to each shoulder, 4.5 cm below
      (down the torso axis), where SMPL's rest skeleton has them;
    - hands: the forearm (elbow -> wrist) extended by SMPL's wrist -> hand length.

    Returns
    -------
    np.ndarray [shape=(n, 24, 3)]
    """
    J = JOINT_INDEX
    m = np.asarray(markers, dtype=np.float64)
    out = np.zeros(m.shape[:-2] + (24, 3))
    for joint, marker in (("left_hip", HIP_L), ("right_hip", HIP_R), ("left_knee", KNEE_L),
                          ("right_knee", KNEE_R), ("left_ankle", ANKLE_L), ("right_ankle", ANKLE_R),
                          ("left_foot", TOE_L), ("right_foot", TOE_R),
                          ("left_shoulder", SHOULDER_L), ("right_shoulder", SHOULDER_R),
                          ("left_elbow", ELBOW_L), ("right_elbow", ELBOW_R),
                          ("left_wrist", WRIST_L), ("right_wrist", WRIST_R)):
        out[..., J[joint], :] = m[..., marker, :]
    hip_mid = 0.5 * (m[..., HIP_L, :] + m[..., HIP_R, :])
    hip_drop = -0.5 * (REST_OFFSETS[J["left_hip"], 1] + REST_OFFSETS[J["right_hip"], 1])
    lower = m[..., LOWER_SPINE, :]
    spine_above_hips = np.linalg.norm(lower - hip_mid, axis=-1, keepdims=True)
    frac = np.clip(hip_drop / np.maximum(spine_above_hips, 1e-6), 0.0, 1.0)
    pelvis = hip_mid + frac * (lower - hip_mid)
    out[..., J["pelvis"], :] = pelvis
    shoulder_mid = 0.5 * (m[..., SHOULDER_L, :] + m[..., SHOULDER_R, :])
    neck = shoulder_mid + 0.05 * _unit(shoulder_mid - pelvis)
    out[..., J["neck"], :] = neck
    heights = np.cumsum([REST_OFFSETS[J[n], 1] for n in ("spine1", "spine2", "spine3", "neck")])
    for name, h in zip(("spine1", "spine2", "spine3"), heights[:3]):
        out[..., J[name], :] = pelvis + (h / heights[3]) * (neck - pelvis)
    # SMPL's collars sit 37 % of the way out to the shoulders and 4.5 cm below them.
    torso_up = _unit(neck - pelvis)
    for side, marker in (("left", SHOULDER_L), ("right", SHOULDER_R)):
        out[..., J[f"{side}_collar"], :] = (shoulder_mid + 0.37 * (m[..., marker, :] - shoulder_mid)
                                            - 0.045 * torso_up)
    out[..., J["head"], :] = 0.5 * (m[..., HEAD_L, :] + m[..., HEAD_R, :])
    for side, elbow, wrist in (("left", ELBOW_L, WRIST_L), ("right", ELBOW_R, WRIST_R)):
        hand_len = np.linalg.norm(REST_OFFSETS[J[f"{side}_hand"]])
        forearm = _unit(m[..., wrist, :] - m[..., elbow, :])
        out[..., J[f"{side}_hand"], :] = m[..., wrist, :] + hand_len * forearm
    return out


def sequence_bones(sequence: DwmSequence, *, fps: int, frames: int | None = None,
                   floor: str = "feet") -> tuple[np.ndarray, np.ndarray]:
    """Rigid bone directions and pelvis path of a sequence, resampled from 25 fps to ``fps``.

    Output frame ``i`` is at time ``i / fps`` from the first motion frame; there are
    ``floor(length / 25 * fps)`` frames unless ``frames`` asks for fewer. Directions are slerped
    and the pelvis interpolated linearly (``upsample.resample_motion``).

    ``floor="feet"`` (``convert``) stands the dancer on its (SMPL-length) legs in every frame:
    the pelvis height is the grounding step's (``ground.pelvis_height``: the lowest leg joint
    on the floor, short real flights kept). The capture's markers put the pelvis higher above
    the feet than SMPL's legs reach, and its vertical drifts, so a fixed floor left the feet
    5-23 cm up in most frames (docs/findings/grounding.md). ``floor="constant"`` removes one
    height so that the 5th percentile of the lowest joint's height is at y = 0, so the pelvis
    follows the capture's lower-spine marker up to a constant. ``floor="track"`` removes the
    capture's slow vertical drift as well: the floor is a running 10th percentile of the lowest
    joint over 8 s (the training cache).

    Returns
    -------
    bones : np.ndarray [shape=(m, 23, 3)] unit directions
    root : np.ndarray [shape=(m, 3)] pelvis, metres
    """
    bones, root = joints_to_bones(markers_to_joints(sequence.markers))
    n_out = int(math.floor(sequence.n_frames * fps / DWM_FPS + 1e-9))
    if frames is not None:
        n_out = min(n_out, int(frames))
    bones, root = resample_motion(bones, root, src_fps=DWM_FPS, dst_fps=fps, frames=n_out)
    lowest = bones_to_joints(bones, root)[..., 1].min(axis=-1)
    if floor == "feet":
        root = pelvis_height(bones, root, fps=fps, smooth=False)
    elif floor == "constant":
        root = root - np.array([0.0, np.percentile(lowest, 5), 0.0])
    elif floor == "track":
        size = max(1, int(FLOOR_WINDOW_S * fps))
        level = percentile_filter(lowest, FLOOR_PERCENTILE, size=size, mode="nearest")
        root = root.copy()
        root[:, 1] -= uniform_filter1d(level, size=size, mode="nearest")
    else:
        raise ValueError(f"floor={floor!r}: expected 'feet', 'constant' or 'track'")
    return bones, root



def read(path: Path, fps: float | None) -> Motion:
    """A sequence folder as a :class:`Motion`: SMPL-24 joints at 25 fps, with its song."""
    try:
        seq = read_sequence(path)
    except DatasetError as exc:
        raise MotionFormatError(str(exc)) from None
    return Motion(name=seq.name, fps=float(DWM_FPS), positions=markers_to_joints(seq.markers),
                  path=path, music=seq.audio, music_start=seq.music_start, source=seq)


def bones_at(motion: Motion, *, fps: int, floor: str = "feet") -> tuple[np.ndarray, np.ndarray]:
    """The rigid bones and pelvis path of a motion read by :func:`read`: :func:`sequence_bones`."""
    return sequence_bones(motion.source, fps=fps, floor=floor)


def is_sequence_folder(path: Path) -> bool:
    """A folder holding ``skeletons.json`` or named ``DANCE_<G>_<N>``."""
    return (path / "skeletons.json").exists() or bool(SEQUENCE_RE.match(path.name))


FORMAT = MotionFormat(name="dwm", suffixes=(), read=read, write=None, folder=is_sequence_folder,
                      bones=bones_at, describe="a Dance-with-Melody sequence folder")
