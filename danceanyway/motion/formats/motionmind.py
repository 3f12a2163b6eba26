"""AIST++ street dance as exported by MotionMind (``<AIST++ name>.t2.json``): read as SMPL-24 joints.

A file holds, per frame, the local rotation (quaternion ``x, y, z, w``) of 19 VRM humanoid
bones and the hips' position (the dataset's README; docs/design/data.md, "AIST++ street dance
(MotionMind)"). How it becomes SMPL-24:

- **Bones**: hips → pelvis, spine → spine1, chest → spine2, neck, head, shoulders → collars,
  upper arms → shoulders, lower arms → elbows, hands → wrists, upper legs → hips, lower legs →
  knees, feet → ankles (:data:`BONES`). SMPL's spine3, toes and palm ends have no bone: their
  local rotation is the identity (they follow their parent).
- **Rest pose**: the rotations apply to a T-pose with identity rest rotations (VRM's
  normalised rest). The skeleton is SMPL's T-pose (``retarget.tpose_offsets``: SMPL's bone
  lengths) turned to face -z, so the **left bones lie along -x**: the export is VRM 0.x-like.
  The convention was decided by anatomy over all 180 clips: with it the toes point the way the
  body faces in every clip (:func:`toes_forward`, median cosine 0.985) and the knees bend
  forward (:func:`hinge_check`, median 0.99 of the flexed frames; 18 clips of nearly straight
  legs below 0.5); with the left bones along +x the toes point backwards in all 180 and the
  knees bend backwards (median 0.01).
- **Facing**: the joints are then turned 180 degrees about y, so the dancer faces +z and its
  left is +x, as in SMPL.
- **Rate**: a file says 60 fps, but in most clips frame 2k repeats frame 2k - 1 (30 fps content
  stored at 60); such a file is read at 30 fps from frames 0, 2, 4, ...
- **Floor**: the root does not travel in this data (hips x = z = 0); the pelvis keeps the
  file's height changes, and one height is removed so that the lowest joint is on the floor
  (its 5th percentile over the clip at y = 0, as for Dance with Melody).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import MotionFormatError
from ...io import parse_json
from ...skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS, quat_to_matrix
from ..core import Motion, check_fps, check_regular_file
from ..retarget import tpose_offsets
from . import MotionFormat

SUFFIX = ".t2.json"
#: The largest file read (the published clips are 0.1-0.7 MB; an hour at 60 fps is ~90 MB). A
#: clip costs about three times its numbers' float64 bytes while read (:func:`read_clip`), and a
#: file of 128 MiB holds at most 64 M numbers (``0,`` each): reading it stays under about 2 GB.
MAX_BYTES = 128 << 20
#: VRM humanoid bone of the file -> SMPL joint.
BONES: dict[str, str] = {
    "hips": "pelvis", "spine": "spine1", "chest": "spine2", "neck": "neck", "head": "head",
    "leftShoulder": "left_collar", "leftUpperArm": "left_shoulder", "leftLowerArm": "left_elbow",
    "leftHand": "left_wrist", "rightShoulder": "right_collar", "rightUpperArm": "right_shoulder",
    "rightLowerArm": "right_elbow", "rightHand": "right_wrist", "leftUpperLeg": "left_hip",
    "leftLowerLeg": "left_knee", "leftFoot": "left_ankle", "rightUpperLeg": "right_hip",
    "rightLowerLeg": "right_knee", "rightFoot": "right_ankle",
}
# Frames are repeats when every odd frame equals the one before to this (the files round to 4 decimals).
_REPEAT_TOL = 1e-6


def clip_name(path: Path) -> str:
    """``gBR_..._ch02`` for ``gBR_..._ch02.t2.json``."""
    return path.name[: -len(SUFFIX)] if path.name.lower().endswith(SUFFIX) else path.stem


#: The largest magnitude read: a quaternion's components lie in [-1, 1] (a little beyond, for
#: unnormalised ones), and the hips within 10 km; beyond, a norm or a sum could overflow.
QUATERNION_LIMIT = 2.0
HIPS_LIMIT = 1e4
#: The most text a clip may hold outside its number lists (its keys, names and clip name: about
#: 1 KB); parsed as Python objects, it is the only part that costs more than its bytes.
MAX_OTHER_BYTES = 1 << 20
#: Frames put through the forward kinematics at a time: the 24 joints' matrices of a chunk
#: (about 3.5 MB), not of the whole clip.
FK_CHUNK = 2048

_WS = r"[ \t\n\r]*"
_NUMBER = r"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?|NaN|-?Infinity"
#: A JSON string (skipped whole, so nothing inside one is taken for a list) or a flat list of
#: numbers (Python's json's NaN and Infinity included).
_STRING_OR_NUMBERS = re.compile(  # possessive (*+): no backtracking state kept per number
    rf'"(?:[^"\\]|\\.)*+"|\[{_WS}(?:(?:{_NUMBER}){_WS}(?:,{_WS}(?:{_NUMBER}){_WS})*+)?\]')


def _parse(text: str, path: Path) -> tuple[Any, list[np.ndarray]]:
    """The JSON of ``text`` with every flat list of numbers read straight into a float64 array
    (``[k]`` in the returned document stands for ``arrays[k]``): 8 bytes a number, where Python's
    json would build a float object and a list slot for each (issue 33: a 32 MB clip took
    1.8 GB). Every such list is replaced, so a list of one int in the result is always one."""
    arrays: list[np.ndarray] = []

    def stand_in(match: re.Match) -> str:
        token = match.group()
        if token[0] == '"':
            return token
        inner = token[1:-1]
        empty = not inner.strip()
        values = np.empty(0) if empty else np.fromstring(inner, sep=",")
        if len(values) != (0 if empty else inner.count(",") + 1):  # the pattern admitted every number
            raise MotionFormatError(f"{path}: a list of numbers could not be read")
        arrays.append(values)
        return f"[{len(arrays) - 1}]"

    rest = _STRING_OR_NUMBERS.sub(stand_in, text)
    if len(rest) > MAX_OTHER_BYTES:
        raise MotionFormatError(f"{path}: not a MotionMind clip ({len(rest) >> 20} MiB outside its lists of numbers; "
                                f"a clip holds about 1 KB there)")
    return parse_json(rest, where=f"{path}", error=MotionFormatError), arrays


def _numbers(value: Any, count: int, *, arrays: list[np.ndarray], what: str, path: Path, limit: float) -> np.ndarray:
    """``value`` (a stand-in for one of ``arrays``, taken from it) as float64 (count,), each
    within ``limit``; one line naming ``path`` otherwise (checked before any arithmetic, so no numpy warning can
    follow)."""
    if isinstance(value, list) and len(value) == 1 and type(value[0]) is int:
        index = value[0]
        value, arrays[index] = arrays[index], None  # taken: the caller's copy is the one kept
    if not isinstance(value, np.ndarray):  # a list holding more than numbers
        if isinstance(value, list) and any(isinstance(v, list) for v in value):
            raise MotionFormatError(f"{path}: {what} must be a flat list of {count} numbers, got nested lists")
        if isinstance(value, list):
            raise MotionFormatError(f"{path}: {what} holds something other than numbers")
        raise MotionFormatError(f"{path}: {what} must be a flat list of {count} numbers, got {type(value).__name__}")
    if len(value) != count:
        raise MotionFormatError(f"{path}: {what} must be a flat list of {count} numbers, got {len(value)} values")
    if not np.isfinite(value).all():
        raise MotionFormatError(f"{path}: {what} holds NaN or infinite values")
    if not (np.abs(value) <= limit).all():
        raise MotionFormatError(f"{path}: {what} holds {float(np.abs(value).max()):.3g}, beyond {limit:g}")
    return value


def read_clip(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """The file's local rotations as unit quaternions (n, 19 bones in :data:`BONES` order,
    ``w, x, y, z``), hips (n, 3) and fps. Peak memory is about three times the numbers' float64
    bytes (the text, the arrays, the quaternions), whatever the file declares."""
    check_regular_file(path, limit=MAX_BYTES, what=f"MotionMind clip ({SUFFIX})")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MotionFormatError(f"{path}: not a MotionMind clip (not UTF-8 text)") from None
    data, arrays = _parse(text, path)
    del text
    if not isinstance(data, dict) or not isinstance(data.get("bones"), dict):
        raise MotionFormatError(f"{path}: not a MotionMind clip (expected a JSON object with 'bones', 'hips', 'n', 'fps')")
    n = data.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise MotionFormatError(f"{path}: 'n' (the frame count) must be a positive integer, got {n!r:.40}")
    fps = check_fps(data.get("fps"), name=f"{path}: 'fps'")
    missing = [b for b in BONES if b not in data["bones"]]
    if missing:
        raise MotionFormatError(f"{path}: lacks the bones {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}")
    quats = np.empty((n, len(BONES), 4))
    for k, bone in enumerate(BONES):  # the file's x, y, z, w as w, x, y, z
        xyzw = _numbers(data["bones"][bone], 4 * n, arrays=arrays, what=f"bone {bone!r}", path=path,
                        limit=QUATERNION_LIMIT).reshape(n, 4)
        quats[:, k, 0], quats[:, k, 1:] = xyzw[:, 3], xyzw[:, :3]
    hips = _numbers(data.get("hips"), 3 * n, arrays=arrays, what="'hips' (metres)", path=path,
                    limit=HIPS_LIMIT).reshape(n, 3)
    del arrays, data
    norms = np.linalg.norm(quats, axis=-1)
    if (norms < 0.5).any() or (norms > 1.5).any():
        raise MotionFormatError(f"{path}: bone rotations are not unit quaternions (norms {norms.min():.2f}-{norms.max():.2f})")
    quats /= norms[..., None]
    return quats, hips, fps


def doubled_frames(local: np.ndarray, hips: np.ndarray) -> bool:
    """Whether every even frame (from the second on) repeats the one before: 30 fps content stored
    at 60, whose frames ``0, 2, 4, ...`` are the content's. ``local``: (n, bones, ...) rotations
    (quaternions or matrices), compared to the files' 4 decimals."""
    later, before = local[2::2], local[1::2][: len(local[2::2])]
    if len(later) < 2:
        return False
    return bool(np.abs(later - before).max() < _REPEAT_TOL
                and np.abs(hips[2::2] - hips[1::2][: len(later)]).max() < _REPEAT_TOL)


def clip_joints(local: np.ndarray, hips: np.ndarray, *, mirrored: bool = False) -> np.ndarray:
    """SMPL-24 joints (n, 24, 3) of a clip's unit quaternions (n, 19, 4: ``w, x, y, z``) and hips,
    facing +z (the module docstring), :data:`FK_CHUNK` frames at a time. ``mirrored`` puts the
    left bones on the other side (the convention this data does not have; for the checks)."""
    offsets = tpose_offsets()
    # The data's rest: SMPL's T-pose turned to face -z (left along -x, the toes along -z).
    offsets[:, 0] *= 1.0 if mirrored else -1.0
    offsets[:, 2] *= -1.0
    columns = [JOINT_INDEX[joint] for joint in BONES.values()]
    joints = np.empty((len(hips), NUM_JOINTS, 3))
    for start in range(0, len(hips), FK_CHUNK):
        part = slice(start, start + FK_CHUNK)
        rotations = np.tile(np.eye(3), (len(hips[part]), NUM_JOINTS, 1, 1))
        rotations[:, columns] = quat_to_matrix(local[part])
        glob, out = np.empty_like(rotations), joints[part]
        glob[:, 0], out[:, 0] = rotations[:, 0], hips[part]
        for j in range(1, NUM_JOINTS):
            p = PARENTS[j]
            glob[:, j] = glob[:, p] @ rotations[:, j]
            out[:, j] = out[:, p] + glob[:, p] @ offsets[j]
    joints[..., 0] *= -1  # turn 180 degrees about y: face +z
    joints[..., 2] *= -1
    joints[..., 1] -= np.percentile(joints[..., 1].min(axis=1), 5)
    return joints


def toes_forward(joints: np.ndarray) -> float:
    """The median cosine between the feet's horizontal direction (ankle to toe) and the body's
    forward (left hip to right hip crossed with up): near 1 for a human, near -1 if mirrored."""
    forward = np.cross(joints[:, JOINT_INDEX["left_hip"]] - joints[:, JOINT_INDEX["right_hip"]],
                       joints[:, JOINT_INDEX["neck"]] - joints[:, 0])
    forward[:, 1] = 0
    out = []
    for side in ("left", "right"):
        toe = joints[:, JOINT_INDEX[f"{side}_foot"]] - joints[:, JOINT_INDEX[f"{side}_ankle"]]
        toe[:, 1] = 0
        out.append(np.einsum("ni,ni->n", toe, forward)
                   / (np.linalg.norm(toe, axis=1) * np.linalg.norm(forward, axis=1) + 1e-12))
    return float(np.median(np.concatenate(out)))


def hinge_check(joints: np.ndarray) -> dict[str, float]:
    """The share of a dance's flexed-knee frames (knee > 3 cm off the hip-ankle line) in which
    the knee lies in front of that line, per leg: near 1 for a human, near 0 if mirrored."""
    left_axis = joints[:, JOINT_INDEX["left_hip"]] - joints[:, JOINT_INDEX["right_hip"]]
    forward = np.cross(left_axis, joints[:, JOINT_INDEX["neck"]] - joints[:, 0])
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    out = {}
    for side in ("left", "right"):
        hip, knee, ankle = (joints[:, JOINT_INDEX[f"{side}_{k}"]] for k in ("hip", "knee", "ankle"))
        bend = knee - (hip + ankle) / 2
        flexed = np.linalg.norm(bend, axis=1) > 0.03
        out[side] = float(np.mean(np.einsum("ni,ni->n", bend[flexed], forward[flexed]) > 0)) if flexed.any() else float("nan")
    return out


def read(path: Path, fps: float | None) -> Motion:
    """A ``.t2.json`` clip as SMPL-24 joints at its content's rate (30 or 60 fps)."""
    local, hips, rate = read_clip(path)
    if doubled_frames(local, hips):
        local, hips, rate = local[::2], hips[::2], rate / 2
    name = clip_name(path)
    return Motion(name=name, fps=rate, positions=clip_joints(local, hips), path=path)


FORMAT = MotionFormat(name="motionmind", suffixes=(SUFFIX,), read=read, write=None,
                      describe="an AIST++ MotionMind clip (.t2.json)")
