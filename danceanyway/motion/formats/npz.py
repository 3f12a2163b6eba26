"""The ``.npz`` motion format: this package's dance layout (read and written), and any npz with
``joints`` (read).

The dance layout keeps everything needed to re-render, re-rig or re-score a dance. Keys
(shape legend: m frames at the output rate, n frames at the model rate, nb beats):

==============  ==================  =====================================================
``joints``      (m, 24, 3) float32  joint positions at ``metadata["fps"]``, metres, y-up
``bones``       (n, 23, 3) float32  unit bone directions at ``metadata["model_fps"]``
``root``        (n, 3) float32      pelvis positions at the model rate, metres
``beat_times``  (nb,) float64       music beats, seconds from the start of the dance
``metadata``    () str              JSON: fps, model_fps, duration, checkpoint_sha256,
                                    seed, package_version, music (+ optional extras)
==============  ==================  =====================================================

``bones`` are rigid (see ``skeleton.rigidify``), so ``bones_to_joints(bones, root)`` is the
model-rate dance and its slerp upsampling is ``joints``. Arrays are stored without pickles:
``np.load(path)`` works with the default ``allow_pickle=False``.

Other npz files are read if they hold ``joints`` (T, 24, 3) in metres, y up; a scalar ``fps``
entry, or the ``fps`` of the JSON ``metadata`` entry, gives the rate, else the caller's.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import MotionFormatError
from ...io import atomic_path, check_writable, parse_json
from ..core import Exportable, Motion, check_fps, check_regular_file
from . import MotionFormat

REQUIRED_METADATA = ("fps", "model_fps", "duration", "checkpoint_sha256", "seed",
                     "package_version", "music")


def write_npz(path: str | os.PathLike, *, joints: np.ndarray, bones: np.ndarray, root: np.ndarray,
              beat_times: np.ndarray, metadata: dict[str, Any], overwrite: bool = False) -> Path:
    """Write a dance ``.npz`` atomically (layout in the module docstring).

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``overwrite`` is false.
    MotionFormatError
        If an array has the wrong shape or ``metadata`` lacks a required key.
    """
    path = check_writable(path, overwrite=overwrite)
    with atomic_path(path, overwrite=overwrite) as tmp:
        _save(tmp, joints=joints, bones=bones, root=root, beat_times=beat_times, metadata=metadata,
              where=str(path))
    return path


def _save(target: Path, *, joints: np.ndarray, bones: np.ndarray, root: np.ndarray,
          beat_times: np.ndarray, metadata: dict[str, Any], where: str) -> None:
    """Check the layout, then write it to ``target`` directly."""
    arrays = _validate({"joints": np.asarray(joints, dtype=np.float32),
                        "bones": np.asarray(bones, dtype=np.float32),
                        "root": np.asarray(root, dtype=np.float32),
                        "beat_times": np.asarray(beat_times, dtype=np.float64)}, dict(metadata), where=where)
    text = json.dumps(metadata, sort_keys=True)
    with open(target, "wb") as fh:  # a file object: np.savez would append '.npz' to a name
        np.savez(fh, metadata=np.array(text), **arrays)


def read_npz(path: str | os.PathLike) -> dict[str, Any]:
    """Read a dance ``.npz``; ``metadata`` comes back as a dict.

    Raises
    ------
    MotionFormatError
        Naming the file if it is missing, not an npz, or lacks the layout's keys.
    """
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(f"{path}: dance file not found")
    return _dance(_load(path)[0], path)


def _dance(contents: dict[str, np.ndarray], path: Path) -> dict[str, Any]:
    missing = [k for k in ("joints", "bones", "root", "beat_times", "metadata") if k not in contents]
    if missing:
        raise MotionFormatError(f"{path}: not a danceanyway dance (missing keys {missing})")
    metadata = parse_json(str(contents["metadata"]), where=f"{path}: metadata", error=MotionFormatError)
    if not isinstance(metadata, dict):
        raise MotionFormatError(f"{path}: metadata must be a JSON object")
    arrays = {k: contents[k] for k in ("joints", "bones", "root", "beat_times")}
    _validate(arrays, metadata, where=str(path))
    return {**arrays, "metadata": metadata}


#: More beats a second than any music has (480 BPM): a file declaring more is not a dance's.
MAX_BEATS_PER_SECOND = 8


def _validate(arrays: dict[str, np.ndarray], metadata: dict[str, Any], *, where: str) -> dict[str, np.ndarray]:
    missing = [k for k in REQUIRED_METADATA if k not in metadata]
    if missing:
        raise MotionFormatError(f"{where}: metadata lacks {missing}")
    joints, bones, root = arrays["joints"], arrays["bones"], arrays["root"]
    if joints.ndim != 3 or joints.shape[1:] != (24, 3):
        raise MotionFormatError(f"{where}: joints have shape {joints.shape}; expected (m, 24, 3)")
    if bones.ndim != 3 or bones.shape[1:] != (23, 3):
        raise MotionFormatError(f"{where}: bones have shape {bones.shape}; expected (n, 23, 3)")
    if root.shape != (bones.shape[0], 3):
        raise MotionFormatError(f"{where}: root has shape {root.shape}; expected ({bones.shape[0]}, 3)")
    for key in ("fps", "model_fps"):
        check_fps(metadata[key], name=f"{where}: metadata {key!r}")
    for key, arr in arrays.items():
        if not np.issubdtype(arr.dtype, np.number):
            raise MotionFormatError(f"{where}: {key} holds {arr.dtype} values, expected numbers")
        if not np.isfinite(arr).all():
            raise MotionFormatError(f"{where}: {key} contain NaN or infinite values")
    beats = arrays["beat_times"]
    if beats.ndim != 1:
        raise MotionFormatError(f"{where}: beat_times has shape {beats.shape}; expected (nb,)")
    seconds = joints.shape[0] / float(metadata["fps"])
    if beats.size > MAX_BEATS_PER_SECOND * (seconds + 1):
        raise MotionFormatError(f"{where}: beat_times holds {beats.size} beats for {seconds:.1f} s of dance "
                                f"(more than {MAX_BEATS_PER_SECOND} a second: no music beats that fast)")
    return arrays


def read(path: Path, fps: float | None) -> Motion:
    """Any npz with ``joints`` as a :class:`Motion` at the file's rate (module docstring).

    A dance npz keeps its arrays and metadata in ``Motion.source``.
    """
    contents, names = _load(path)
    if "joints" not in contents:
        raise MotionFormatError(f"{path}: npz has keys {sorted(names)}, expected 'joints' (T, 24, 3)")
    if all(k in contents for k in ("bones", "root", "beat_times", "metadata")):
        dance = _dance(contents, path)
        return Motion(name=path.stem, fps=float(dance["metadata"]["fps"]), positions=dance["joints"],
                      path=path, source=dance)
    if "fps" in contents:
        fps = _scalar_fps(contents["fps"], path)
    elif "metadata" in contents:
        meta = _metadata(contents["metadata"], path)
        if "fps" in meta:
            fps = _scalar_fps(np.asarray(meta["fps"]), path)
    if fps is None:
        raise MotionFormatError(f"{path}: npz stores no frame rate ('fps'); give one (--fps)")
    return Motion(name=path.stem, fps=fps, positions=contents["joints"], path=path)


def write(path: Path, dance: Exportable) -> None:
    """A dance in the layout of the module docstring, written to ``path`` directly."""
    _save(path, joints=dance.joints, bones=dance.bones, root=dance.root, beat_times=dance.beat_times,
          metadata=dance.metadata, where=str(path))


#: The arrays of an npz that are read; any other is left compressed in the file (an unused
#: array costs no memory, however large it declares itself).
USED_KEYS = ("joints", "bones", "root", "beat_times", "metadata", "fps")
#: The largest npz read (a 2-hour dance at 60 fps is about 0.2 GiB).
MAX_NPZ_BYTES = 4 << 30
#: How far a used array may inflate: to this many times its compressed bytes, plus
#: :data:`INFLATE_ALLOWANCE`. Motion compresses to about half at best (a still pose much
#: further: ten minutes of one pose is 10 MB, inside the allowance); deflate's own limit is
#: about 1000 times, which is what a zip bomb uses (445 KB inflating to 432 MB).
MAX_INFLATE_RATIO = 100
INFLATE_ALLOWANCE = 16 << 20


def _load(path: Path) -> tuple[dict[str, np.ndarray], list[str]]:
    """The used arrays of ``path`` (:data:`USED_KEYS`) and the names of all its arrays; each used
    array's sizes are checked before it is read (:func:`_check_member`)."""
    try:
        check_regular_file(path, limit=MAX_NPZ_BYTES, what="npz file")
        with np.load(path, allow_pickle=False) as data:
            for info in data.zip.infolist():
                if info.filename.removesuffix(".npy") in USED_KEYS:
                    _check_member(data.zip, info, path)
            return {key: data[key] for key in data.files if key in USED_KEYS}, list(data.files)
    except MotionFormatError:
        raise
    except FileNotFoundError:
        raise MotionFormatError(f"{path}: no such npz file") from None
    except Exception as exc:  # zipfile / numpy raise many types for foreign files
        # numpy's own advice here is to load the file unsafely (allow_pickle): never.
        if "contains pickled" in str(exc):
            raise MotionFormatError(f"{path}: cannot read npz: not a zip of .npy arrays (numpy would unpickle "
                                    f"it, which this package never does: a pickle can run code)") from None
        if "allow_pickle" in str(exc):
            raise MotionFormatError(f"{path}: cannot read npz: it holds arrays of Python objects, which this "
                                    f"package never unpickles (a pickle can run code)") from None
        raise MotionFormatError(f"{path}: cannot read npz ({type(exc).__name__}: {exc})") from None


def _check_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> None:
    """An array's sizes, before numpy allocates it: its inflated size within
    :data:`MAX_INFLATE_RATIO` of its compressed one (zipfile never inflates past the size it
    declares), and the shape its ``.npy`` header declares within those bytes (numpy allocates
    the declared shape before it reads a byte)."""
    key = info.filename.removesuffix(".npy")
    if info.file_size > INFLATE_ALLOWANCE + MAX_INFLATE_RATIO * info.compress_size:
        raise MotionFormatError(f"{path}: its {key!r} array inflates to {info.file_size / 1e6:.1f} MB from "
                                f"{info.compress_size / 1e3:.1f} KB (over {MAX_INFLATE_RATIO} times: not motion "
                                f"data; save it with numpy.savez)")
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        if version not in ((1, 0), (2, 0)):
            raise MotionFormatError(f"{path}: its {key!r} array is in .npy format {version}, not 1.0 or 2.0")
        reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, dtype = reader(member)
        header = member.tell()
    declared = math.prod(shape) * dtype.itemsize
    if declared > info.file_size - header:
        raise MotionFormatError(f"{path}: its {key!r} array declares shape {shape} of {dtype} ({declared} bytes) "
                                f"but holds {info.file_size - header} bytes")


def _scalar_fps(value: np.ndarray, path: Path) -> float:
    if value.size != 1:
        raise MotionFormatError(f"{path}: 'fps' entry has shape {value.shape}, expected a scalar")
    return check_fps(value.reshape(()).item(), name=f"{path}: 'fps'")


def _metadata(value: np.ndarray, path: Path) -> dict:
    meta = parse_json(str(value.reshape(()).item()), where=f"{path}: 'metadata' entry", error=MotionFormatError)
    if not isinstance(meta, dict):
        raise MotionFormatError(f"{path}: 'metadata' entry is not a JSON object")
    return meta


FORMAT = MotionFormat(name="npz", suffixes=(".npz",), read=read, write=write,
                      describe="a .npz (danceanyway dance or joints)")
