"""The BVH motion format: SMPL-24 motion written for rigs, and an independent reader.

The writer turns local axis-angle rotations into a BVH file a rigged character can be driven
with (Blender, Unity, Mixamo retargeting). Conventions of the file it writes:

- HIERARCHY: the SMPL-24 tree with the rest offsets as OFFSETs, depth-first from the pelvis;
  each leaf joint (feet, head, hands) gets an ``End Site`` at half its own offset past it, so
  importers that build bones joint-to-child give those joints a visible bone.
- Units: centimetres by default (``scale=100``), y-up, +z forward, as Blender/Mixamo expect.
- Channels: the root has ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every
  other joint ``Zrotation Xrotation Yrotation``; angles in degrees. As in every BVH reader, the
  rotation channels compose in listed order, ``R_local = Rz(z) @ Rx(x) @ Ry(y)`` (intrinsic
  Z, then X, then Y), and a child is placed at ``parent_pos + R_parent_global @ OFFSET``.
- The root OFFSET is zero, so readers that add the OFFSET to the position channels and readers
  that do not agree.

The reader (:func:`read_bvh`, :func:`bvh_forward_kinematics`) implements the BVH semantics
from scratch, without :mod:`danceanyway.skeleton`'s FK, so a write -> read -> FK round trip is
a real check of the writer.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from ...errors import ConfigError, MotionFormatError
from ...io import atomic_path, check_writable
from ...skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, REST_OFFSETS, axis_angle_to_matrix
from ..core import (
    Exportable, Motion, check_angles, check_fps, check_positive, check_regular_file, check_rotations,
)
from . import MotionFormat

#: The largest BVH read: 1 GiB (2 hours at 120 fps of an SMPL-24 skeleton is about 0.6 GiB).
MAX_BVH_BYTES = 1 << 30
#: The deepest joint nesting read (SMPL-24: 9 below the pelvis; mocap rigs with fingers ~15).
MAX_BVH_DEPTH = 64

# Rotation channel order written for every joint (R_local = Rz @ Rx @ Ry).
ROTATION_CHANNELS: tuple[str, str, str] = ("Zrotation", "Xrotation", "Yrotation")
POSITION_CHANNELS: tuple[str, str, str] = ("Xposition", "Yposition", "Zposition")
# End Site of a leaf joint, as a fraction of the leaf's own offset from its parent.
END_SITE_FRACTION = 0.5
# cos(x) below this: the Z and Y axes coincide (gimbal lock), only z + y or z - y is defined.
_GIMBAL_EPS = 1e-7


def matrix_to_euler_zxy(R: np.ndarray) -> np.ndarray:
    """Euler angles (z, x, y) in radians with ``R = Rz(z) @ Rx(x) @ Ry(y)``.

    Parameters
    ----------
    R : np.ndarray [shape=(..., 3, 3)] rotation matrices.

    Returns
    -------
    zxy : np.ndarray [shape=(..., 3)], x in [-pi/2, pi/2]. At gimbal lock (x = +-pi/2) the
        whole turn about the shared axis goes to z and y is 0, so the matrix is still exact.
    """
    R = np.asarray(R, dtype=np.float64)
    # R = [[cz cy - sz sx sy, -sz cx, cz sy + sz sx cy],
    #      [sz cy + cz sx sy,  cz cx, sz sy - cz sx cy],
    #      [-cx sy,            sx,    cx cy          ]]
    cx = np.hypot(R[..., 0, 1], R[..., 1, 1])
    x = np.arctan2(R[..., 2, 1], cx)
    locked = cx < _GIMBAL_EPS
    z = np.where(locked, np.arctan2(R[..., 1, 0], R[..., 0, 0]), np.arctan2(-R[..., 0, 1], R[..., 1, 1]))
    y = np.where(locked, 0.0, np.arctan2(-R[..., 2, 0], R[..., 2, 2]))
    return np.stack([z, x, y], axis=-1)


def _dfs_order() -> list[int]:
    order: list[int] = []
    stack = [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed([c for c in range(NUM_JOINTS) if PARENTS[c] == j]))
    return order


def write_bvh(
    path: str | os.PathLike,
    *,
    rotations: np.ndarray,
    root: np.ndarray,
    fps: float,
    offsets: np.ndarray = REST_OFFSETS,
    joint_names: tuple[str, ...] = JOINT_NAMES,
    scale: float = 100.0,
    overwrite: bool = False,
) -> Path:
    """Write SMPL-24 motion as a BVH file (atomically).

    Parameters
    ----------
    path : str or PathLike
        Destination ``.bvh`` file.
    rotations : np.ndarray [shape=(n, 24, 3)]
        Local axis-angle rotations, SMPL joint order (e.g. from
        :func:`danceanyway.skeleton.bones_to_rotations`).
    root : np.ndarray [shape=(n, 3)]
        Pelvis positions in metres.
    fps : float
        Frame rate; the file's ``Frame Time`` is ``1 / fps``.
    offsets : np.ndarray [shape=(24, 3)]
        Rest offset of each joint from its parent, metres.
    joint_names : tuple of 24 str
        Names written in the hierarchy (no whitespace, unique).
    scale : float
        File units per metre (100: centimetres).
    overwrite : bool
        Replace an existing file instead of raising :class:`OutputExistsError`.

    Returns
    -------
    path : Path
    """
    path = check_writable(path, overwrite=overwrite)
    text = bvh_text(rotations=rotations, root=root, fps=fps, offsets=offsets, joint_names=joint_names,
                    scale=scale)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def bvh_text(*, rotations: np.ndarray, root: np.ndarray, fps: float, offsets: np.ndarray = REST_OFFSETS,
             joint_names: tuple[str, ...] = JOINT_NAMES, scale: float = 100.0) -> str:
    """The BVH file of a motion (arguments as :func:`write_bvh`)."""
    rotations, root = check_rotations(rotations, root)
    fps = check_positive(fps, name="fps")
    scale = check_positive(scale, name="scale")
    offsets = np.asarray(offsets, dtype=np.float64)
    if offsets.shape != (NUM_JOINTS, 3) or not np.all(np.isfinite(offsets)):
        raise MotionFormatError(f"offsets: expected finite shape (24, 3), got {tuple(offsets.shape)}")
    names = tuple(joint_names)
    if len(names) != NUM_JOINTS or len(set(names)) != NUM_JOINTS or any(
        not n or any(ch.isspace() for ch in n) or n in "{}" for n in names
    ):
        raise ConfigError(
            f"joint_names: expected 24 unique names without whitespace, got {len(names)}: {names!r}"
        )

    order = _dfs_order()
    lines = _hierarchy_lines(order, names, offsets * scale)
    # Per-frame Euler angles can wrap at +-180 degrees; unwrapping over time keeps every
    # frame's rotation and stops importers from interpolating the long way round.
    euler = np.unwrap(matrix_to_euler_zxy(axis_angle_to_matrix(rotations[:, order])), axis=0)
    data = np.concatenate([root * scale, np.degrees(euler).reshape(len(root), -1)], axis=1)
    lines += ["MOTION", f"Frames: {len(root)}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [" ".join(f"{x:.6f}" for x in row) for row in data]
    return "\n".join(lines) + "\n"


def _hierarchy_lines(order: list[int], names: tuple[str, ...], offsets: np.ndarray) -> list[str]:
    """The HIERARCHY section: joints depth-first, each leaf with an End Site (file units)."""
    lines = ["HIERARCHY"]
    depth = 0

    def emit(text: str) -> None:
        lines.append("\t" * depth + text)

    def fmt(v: np.ndarray) -> str:
        return " ".join(f"{x:.6f}" for x in v)

    open_stack: list[int] = []
    for j in order:
        while open_stack and open_stack[-1] != PARENTS[j]:
            open_stack.pop()
            depth -= 1
            emit("}")
        is_root = j == 0
        emit(f"ROOT {names[j]}" if is_root else f"JOINT {names[j]}")
        emit("{")
        depth += 1
        emit(f"OFFSET {fmt(np.zeros(3) if is_root else offsets[j])}")
        emit(f"CHANNELS 6 {' '.join(POSITION_CHANNELS + ROTATION_CHANNELS)}" if is_root
             else f"CHANNELS 3 {' '.join(ROTATION_CHANNELS)}")
        if all(PARENTS[c] != j for c in range(NUM_JOINTS)):
            emit("End Site")
            emit("{")
            emit(f"\tOFFSET {fmt(offsets[j] * END_SITE_FRACTION)}")
            emit("}")
        open_stack.append(j)
    while open_stack:
        open_stack.pop()
        depth -= 1
        emit("}")
    return lines


# --------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class BvhMotion:
    """A parsed BVH file.

    Attributes
    ----------
    names : tuple of str, the ROOT/JOINT names in file (depth-first) order, J of them.
    parents : tuple of int, parent index of each joint (-1 for the root).
    offsets : np.ndarray [shape=(J, 3)] OFFSET of each joint, file units.
    channels : tuple of tuple of str, each joint's channel names in file order.
    frames : np.ndarray [shape=(n, c)] channel values, c = total channel count.
    frame_time : float, seconds per frame.
    end_sites : tuple of (int, np.ndarray (3,)) — parent joint index and OFFSET of each End Site.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    frames: np.ndarray
    frame_time: float
    end_sites: tuple[tuple[int, np.ndarray], ...] = ()


_VALID_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}


class _Tokens:
    """Whitespace tokens of the HIERARCHY part, with line numbers for error messages."""

    def __init__(self, lines: list[str], path: Path) -> None:
        self.items = [(tok, i + 1) for i, line in enumerate(lines) for tok in line.split()]
        self.pos = 0
        self.path = path

    def fail(self, expected: str) -> MotionFormatError:
        if self.pos < len(self.items):
            tok, line = self.items[self.pos]
            return MotionFormatError(f"{self.path}: malformed BVH at line {line}: expected {expected}, got {tok!r}")
        return MotionFormatError(f"{self.path}: malformed BVH: expected {expected}, got end of file")

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def next(self, expected: str) -> str:
        if self.pos >= len(self.items):
            raise self.fail(expected)
        tok = self.items[self.pos][0]
        self.pos += 1
        return tok

    def expect(self, word: str) -> None:
        if self.peek() != word:
            raise self.fail(repr(word))
        self.pos += 1

    def number(self, expected: str) -> float:
        tok = self.peek()
        try:
            value = float(tok) if tok is not None else None
        except ValueError:
            value = None
        if value is None or not math.isfinite(value):
            raise self.fail(expected)
        self.pos += 1
        return value


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    """Parse a BVH file.

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    motion : BvhMotion

    Raises
    ------
    MotionFormatError
        The file is missing, not text, or not a well-formed single-root BVH; the message names
        the file and the line.
    """
    path = Path(path)
    try:
        check_regular_file(path, limit=MAX_BVH_BYTES, what="BVH file")
        text = path.read_bytes().decode("utf-8-sig")  # a UTF-8 byte-order mark is allowed
    except FileNotFoundError:
        raise MotionFormatError(f"{path}: no such BVH file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MotionFormatError(f"{path}: cannot read as a BVH text file ({exc})") from None
    lines = text.splitlines()
    motion_at = next((i for i, line in enumerate(lines) if line.strip() == "MOTION"), None)
    if motion_at is None:
        raise MotionFormatError(f"{path}: malformed BVH: no MOTION section")
    tree = _Hierarchy(_Tokens(lines[:motion_at], path))
    frames, frame_time = _parse_frames(lines, motion_at, sum(len(c) for c in tree.channels), path)
    return BvhMotion(
        names=tuple(tree.names), parents=tuple(tree.parents), offsets=np.array(tree.offsets, dtype=np.float64),
        channels=tuple(tree.channels), frames=frames, frame_time=frame_time, end_sites=tuple(tree.end_sites),
    )


class _Hierarchy:
    """The HIERARCHY section, parsed depth-first from its tokens: one ROOT and its joints."""

    def __init__(self, toks: _Tokens) -> None:
        self.toks = toks
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_sites: list[tuple[int, np.ndarray]] = []
        toks.expect("HIERARCHY")
        toks.expect("ROOT")
        self.joint(-1)
        if toks.peek() is not None:
            raise toks.fail("MOTION after the single ROOT")

    def offset(self) -> list[float]:
        self.toks.expect("OFFSET")
        return [self.toks.number("an OFFSET number") for _ in range(3)]

    def joint(self, parent: int, depth: int = 0) -> None:
        toks, index = self.toks, len(self.names)
        if depth > MAX_BVH_DEPTH:
            raise MotionFormatError(f"{toks.path}: malformed BVH: joints nested deeper than {MAX_BVH_DEPTH} levels "
                                    f"(a human skeleton has about 10)")
        self.names.append(toks.next("a joint name"))
        self.parents.append(parent)
        toks.expect("{")
        self.offsets.append(self.offset())
        self.channels.append(self.channel_list())
        while toks.peek() != "}":
            word = toks.peek()
            if word == "JOINT":
                toks.pos += 1
                self.joint(index, depth + 1)
            elif word == "End":
                toks.pos += 1
                toks.expect("Site")
                toks.expect("{")
                self.end_sites.append((index, np.array(self.offset())))
                toks.expect("}")
            else:
                raise toks.fail("'JOINT', 'End Site' or '}'")
        toks.expect("}")

    def channel_list(self) -> tuple[str, ...]:
        toks = self.toks
        toks.expect("CHANNELS")
        count = toks.number("a channel count")
        if count != int(count) or not 0 <= count <= 6:
            toks.pos -= 1
            raise toks.fail("a channel count 0..6")
        chans = []
        for _ in range(int(count)):
            if toks.peek() not in _VALID_CHANNELS:
                raise toks.fail("a channel name (X/Y/Z position/rotation)")
            chans.append(toks.next("a channel name"))
        return tuple(chans)


def _parse_frames(lines: list[str], motion_at: int, n_channels: int, path: Path) -> tuple[np.ndarray, float]:
    """The MOTION section: ``Frames:``, ``Frame Time:`` and one row of channel values per frame."""

    def header(i: int, label: str) -> str:
        if i >= len(lines) or not lines[i].strip().startswith(label):
            got = lines[i].strip() if i < len(lines) else "end of file"
            raise MotionFormatError(f"{path}: malformed BVH at line {i + 1}: expected {label!r}, got {got!r}")
        return lines[i].strip()[len(label):].strip()

    n_text = header(motion_at + 1, "Frames:")
    t_text = header(motion_at + 2, "Frame Time:")
    try:
        n_frames = int(n_text)
        frame_time = float(t_text)
    except ValueError:
        raise MotionFormatError(
            f"{path}: malformed BVH: Frames {n_text!r} / Frame Time {t_text!r} are not numbers"
        ) from None
    if n_frames < 0 or not math.isfinite(frame_time) or frame_time <= 0:
        raise MotionFormatError(
            f"{path}: malformed BVH: expected Frames >= 0 and Frame Time > 0, got {n_frames} and {frame_time}"
        )
    rows = [line for line in lines[motion_at + 3:] if line.strip()]
    if len(rows) != n_frames:
        raise MotionFormatError(f"{path}: malformed BVH: header says {n_frames} frames, found {len(rows)} rows")
    values: list[list[float]] = []
    for i, row in enumerate(rows):
        fields = row.split()
        if len(fields) != n_channels:
            raise MotionFormatError(f"{path}: malformed BVH: frame {i} has {len(fields)} values, "
                                    f"the hierarchy declares {n_channels} channels")
        try:
            values.append([float(v) for v in fields])
        except ValueError as exc:
            raise MotionFormatError(f"{path}: malformed BVH: frame {i} has a non-numeric value ({exc})") from None
    return np.array(values, dtype=np.float64).reshape(n_frames, n_channels), frame_time


def _elementary(axis: str, angle_deg: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) about one coordinate axis by angles in degrees."""
    a = np.radians(angle_deg)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    if axis == "X":
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == "Y":
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    else:
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def bvh_forward_kinematics(motion: BvhMotion, joints: list[int] | None = None) -> np.ndarray:
    """World positions of ROOT/JOINTs of a parsed BVH, in the file's units.

    Each joint's local transform translates by OFFSET plus its position channels and rotates by
    its rotation channels composed in listed order; children are placed in the parent's frame.

    Parameters
    ----------
    motion : BvhMotion
    joints : list of int, optional
        The joints wanted (default: all). Only they and their ancestors are computed, so a file
        with thousands of joints nobody reads costs what its wanted joints cost.

    Returns
    -------
    positions : np.ndarray [shape=(n, len(joints), 3)], in ``joints`` order (``motion.names`` by default).
    """
    n = motion.frames.shape[0]
    wanted = list(range(len(motion.names))) if joints is None else list(joints)
    needed: set[int] = set()
    for j in wanted:
        while j >= 0 and j not in needed:
            needed.add(j)
            j = motion.parents[j]
    starts = np.cumsum([0] + [len(c) for c in motion.channels])
    positions: dict[int, np.ndarray] = {}
    rotations: dict[int, np.ndarray] = {}
    for j in sorted(needed):  # parents come before their children in a BVH
        local_t = np.broadcast_to(motion.offsets[j], (n, 3)).copy()
        local_r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        for k, name in enumerate(motion.channels[j]):
            values = motion.frames[:, starts[j] + k]
            axis = name[0]
            if name.endswith("position"):
                local_t[:, "XYZ".index(axis)] += values
            else:
                local_r = local_r @ _elementary(axis, values)
        p = motion.parents[j]
        if p < 0:
            positions[j], rotations[j] = local_t, local_r
        else:
            positions[j] = positions[p] + np.einsum("nij,nj->ni", rotations[p], local_t)
            rotations[j] = rotations[p] @ local_r
    return np.stack([positions[j] for j in wanted], axis=1) if wanted else np.zeros((n, 0, 3))


def read(path: Path, fps: float | None) -> Motion:
    """A BVH with the SMPL-24 joint names -> joint positions in metres at its frame rate.

    The file's unit is inferred from its OFFSETs against the SMPL rest offsets (centimetres
    in the files this package writes, but metres and inches exist in the wild).
    """
    bvh = read_bvh(path)
    missing = [name for name in JOINT_NAMES if name not in bvh.names]
    if missing:
        raise MotionFormatError(
            f"{path}: BVH lacks SMPL-24 joints {missing[:5]}{'...' if len(missing) > 5 else ''}; "
            f"expected the joint names written by danceanyway's BVH export"
        )
    order = [bvh.names.index(name) for name in JOINT_NAMES]
    file_len = np.linalg.norm(np.asarray(bvh.offsets, dtype=np.float64)[order[1:]], axis=-1).sum()
    unit = file_len / np.linalg.norm(REST_OFFSETS[1:], axis=-1).sum()
    if not (np.isfinite(unit) and unit > 0) or bvh.frames.shape[0] == 0:
        raise MotionFormatError(f"{path}: BVH has no frames or zero-length OFFSETs")
    check_fps(1.0 / bvh.frame_time, name=f"{path}: BVH Frame Time {bvh.frame_time:g} s")
    channels = [name for joint in bvh.channels for name in joint]
    rotation_columns = [k for k, name in enumerate(channels) if name.endswith("rotation")]
    check_angles(bvh.frames[:, rotation_columns], name=str(path), what="its rotation channels", degrees=True)
    joints = bvh_forward_kinematics(bvh, order) / unit
    return Motion(name=path.stem, fps=1.0 / float(bvh.frame_time), positions=joints, path=path)


def write(path: Path, dance: Exportable) -> None:
    """A dance as BVH at its output rate (rotations and the pelvis path), written directly."""
    path.write_text(bvh_text(rotations=dance.rotations, root=dance.joints[:, 0], fps=dance.fps),
                    encoding="utf-8")


FORMAT = MotionFormat(name="bvh", suffixes=(".bvh",), read=read, write=write,
                      describe="a .bvh (SMPL-24 joint names)")
