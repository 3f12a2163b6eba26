"""AIST++ reader: sequence names, motion pickles, splits, ignore list and music files.

Layout (REFERENCE §3)::

    AIST/motions/<seq>.pkl            smpl_poses (N, 72) | (N, 24, 3), smpl_trans (N, 3),
                                      smpl_scaling (1,), smpl_loss; 60 fps
    AIST/splits/crossmodal_{train,val,test}.txt
    AIST/ignore_list.txt              badly reconstructed sequences (or splits/ignore_list.txt)
    MUSIC/<music id>.wav              the AIST Dance DB songs, a separate download

Shape legend: n frames, j = 24 joints, k = 23 bones.
"""

from __future__ import annotations

import os
import pickle
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import DatasetError, MotionFormatError

AIST_FPS = 60
SPLITS: tuple[str, ...] = ("train", "val", "test")
SPLIT_FILES: dict[str, str] = {s: f"crossmodal_{s}.txt" for s in SPLITS}
MUSIC_EXTENSIONS: tuple[str, ...] = (".wav", ".mp3", ".flac", ".ogg")

GENRES: dict[str, str] = {
    "gBR": "Break", "gPO": "Pop", "gLO": "Lock", "gMH": "Middle Hip-hop", "gLH": "LA Hip-hop",
    "gHO": "House", "gWA": "Waack", "gKR": "Krump", "gJS": "Street Jazz", "gJB": "Ballet Jazz",
}

_NAME_FIELDS = (
    ("genre", r"g[A-Z]{2}"), ("situation", r"s[A-Z]{2}"), ("camera", r"c(All|\d{2})"),
    ("dancer", r"d\d{2}"), ("music_id", r"m[A-Z]{2}\d"), ("choreo", r"ch\d{2}"),
)
_MUSIC_ID = re.compile(r"m([A-Z]{2})(\d)")


class SequenceName(NamedTuple):
    """The six fields of an AIST++ sequence name, each with its prefix (``"gBR"``, ``"mBR0"``)."""

    genre: str
    situation: str
    camera: str
    dancer: str
    music_id: str
    choreo: str


def parse_sequence_name(name: str) -> SequenceName:
    """Split ``gBR_sBM_cAll_d04_mBR0_ch01`` into genre, situation, camera, dancer, music, choreo.

    A trailing ``.pkl`` is accepted. Raises :class:`DatasetError` for a malformed name.
    """
    stem = name[:-4] if name.endswith(".pkl") else name
    parts = stem.split("_")
    if len(parts) != len(_NAME_FIELDS):
        raise DatasetError(
            f"sequence name {name!r}: expected 6 '_'-separated fields "
            f"genre_situation_camera_dancer_music_choreo (e.g. gBR_sBM_cAll_d04_mBR0_ch01), "
            f"got {len(parts)}"
        )
    for part, (field_name, pattern) in zip(parts, _NAME_FIELDS):
        if not re.fullmatch(pattern, part):
            raise DatasetError(
                f"sequence name {name!r}: field {field_name} is {part!r}, expected /{pattern}/ "
                f"(e.g. gBR_sBM_cAll_d04_mBR0_ch01)"
            )
    return SequenceName(*parts)


def tempo_from_music_id(music_id: str) -> float:
    """Nominal tempo (BPM) of an AIST music id: ``mHO<d>`` → 110 + 5d, others → 80 + 10d."""
    match = _MUSIC_ID.fullmatch(music_id)
    if match is None:
        raise DatasetError(f"music id {music_id!r}: expected m<GENRE><digit>, e.g. mBR0")
    genre, digit = match.group(1), int(match.group(2))
    return float(110 + 5 * digit) if genre == "HO" else float(80 + 10 * digit)


# --------------------------------------------------------------------------------------------
# Motion files


@dataclass(frozen=True)
class Motion:
    """One AIST++ motion at its capture rate.

    Attributes
    ----------
    poses : np.ndarray [shape=(n, 24, 3), float64]
        Local axis-angle rotation of every SMPL joint (joint 0 is the global orientation).
    trans : np.ndarray [shape=(n, 3), float64]
        Root translation in metres (``smpl_trans / smpl_scaling``), without SMPL's J0.
    scaling : float
        The fitted ``smpl_scaling`` the stored translation was divided by.
    fps : int
        Frame rate (60 for AIST++).
    """

    poses: np.ndarray
    trans: np.ndarray
    scaling: float
    fps: int = AIST_FPS

    @property
    def n_frames(self) -> int:
        return int(self.poses.shape[0])


class _NumpyUnpickler(pickle.Unpickler):
    """Unpickler that only builds numpy arrays and scalars.

    Motion pickles come from a download; refusing every other global means a tampered file
    cannot run code, and a pickle of some other object fails with a clear error.
    """

    _ALLOWED = {
        ("numpy", "ndarray"), ("numpy", "dtype"), ("_codecs", "encode"),
        ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
        ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
    }

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self._ALLOWED or module == "numpy.dtypes":
            with warnings.catch_warnings():
                # numpy 2 reads numpy 1 pickles through the deprecated numpy.core alias.
                warnings.simplefilter("ignore", DeprecationWarning)
                return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def _read_pickle(path: Path) -> Any:
    try:
        with open(path, "rb") as fh:
            return _NumpyUnpickler(fh, encoding="latin1").load()
    except FileNotFoundError:
        raise MotionFormatError(f"{path}: motion file not found") from None
    except IsADirectoryError:
        raise MotionFormatError(f"{path}: is a directory, expected a motion .pkl file") from None
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError,
            ImportError, IndexError, KeyError, MemoryError) as exc:
        raise MotionFormatError(
            f"{path}: not a readable AIST++ motion pickle (truncated or corrupt: {exc})"
        ) from None


def _as_array(path: Path, key: str, value: Any) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionFormatError(
            f"{path}: {key} must be numeric, got {type(value).__name__}"
        ) from None
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise MotionFormatError(f"{path}: {key} has {bad} non-finite values (NaN or inf)")
    return arr


def load_motion(path: str | os.PathLike) -> Motion:
    """Read an AIST++ ``motions/<seq>.pkl``.

    Parameters
    ----------
    path : str or PathLike
        The pickle, holding ``smpl_poses`` [shape=(n, 72) or (n, 24, 3)], ``smpl_trans``
        [shape=(n, 3)] and ``smpl_scaling`` [shape=(1,)] (``smpl_loss`` is ignored).

    Returns
    -------
    Motion
        ``poses`` (n, 24, 3) float64, ``trans`` (n, 3) in metres, ``scaling``, ``fps=60``.

    Raises
    ------
    MotionFormatError
        Naming the file, for a missing or corrupt file, a keypoints3d file, missing keys, wrong
        shapes, mismatched frame counts, non-finite values or a non-positive scaling.
    """
    path = Path(path)
    data = _read_pickle(path)
    if not isinstance(data, dict):
        raise MotionFormatError(
            f"{path}: expected a dict with smpl_poses, smpl_trans, smpl_scaling, "
            f"got {type(data).__name__}"
        )
    required = ("smpl_poses", "smpl_trans", "smpl_scaling")
    missing = [k for k in required if k not in data]
    if missing:
        if "keypoints3d" in data or "keypoints3d_optim" in data:
            raise MotionFormatError(
                f"{path}: this is an AIST++ keypoints3d file, not a motion file "
                f"(expected smpl_poses, smpl_trans, smpl_scaling)"
            )
        raise MotionFormatError(
            f"{path}: missing keys {missing}; an AIST++ motion file has "
            f"smpl_poses, smpl_trans, smpl_scaling (found {sorted(map(str, data))})"
        )
    poses = _as_array(path, "smpl_poses", data["smpl_poses"])
    trans = _as_array(path, "smpl_trans", data["smpl_trans"])
    scaling = _as_array(path, "smpl_scaling", data["smpl_scaling"]).reshape(-1)

    if poses.ndim == 2 and poses.shape[1] == 72:
        poses = poses.reshape(-1, 24, 3)
    if poses.ndim != 3 or poses.shape[1:] != (24, 3) or poses.shape[0] == 0:
        raise MotionFormatError(
            f"{path}: smpl_poses has shape {poses.shape}, "
            f"expected (n, 72) or (n, 24, 3) with n >= 1"
        )
    if trans.shape != (poses.shape[0], 3):
        raise MotionFormatError(
            f"{path}: smpl_trans has shape {trans.shape}, expected ({poses.shape[0]}, 3) "
            f"to match smpl_poses' {poses.shape[0]} frames"
        )
    if scaling.size != 1 or not scaling[0] > 0:
        raise MotionFormatError(
            f"{path}: smpl_scaling is {scaling.tolist()}, expected one positive number"
        )
    s = float(scaling[0])
    return Motion(poses=poses, trans=trans / s, scaling=s, fps=AIST_FPS)


def downsample_motion(motion: Motion, *, fps: int) -> Motion:
    """Keep every ``motion.fps // fps``-th frame, starting at frame 0.

    Frame i of the result is the captured pose at time i / fps exactly, which is what the
    audio frame i (centred at i * hop / sample_rate = i / fps) describes. Picking frames keeps
    every pose a real, rigid SMPL pose; averaging would blur rotations and shrink bones.
    """
    if fps <= 0 or motion.fps % fps != 0:
        raise DatasetError(
            f"fps={fps}: the motion's {motion.fps} fps must be an integer multiple of it"
        )
    step = motion.fps // fps
    return Motion(poses=motion.poses[::step], trans=motion.trans[::step],
                  scaling=motion.scaling, fps=fps)


def motion_to_bones(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Unit bone directions and pelvis trajectory of a motion, at the motion's own rate.

    The pelvis is placed as the SMPL model places it (``trans + SMPL_J0``) because the AIST++
    metric features were computed on SMPL-model joints.

    Returns
    -------
    bones : np.ndarray [shape=(n, 23, 3), float64]
    root : np.ndarray [shape=(n, 3), float64], metres
    """
    from ..skeleton import forward_kinematics, joints_to_bones

    joints = forward_kinematics(motion.poses, motion.trans, add_j0=True)
    return joints_to_bones(joints)


# --------------------------------------------------------------------------------------------
# Dataset folder


def _read_name_list(path: Path) -> list[str]:
    """Non-empty, whitespace-stripped lines; a missing final newline is fine."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{path}: not a text file ({exc})") from None
    return [line.strip() for line in text.splitlines() if line.strip()]


class AistDataset:
    """An AIST++ annotation folder plus a folder of AIST Dance DB music.

    Parameters
    ----------
    root : str or PathLike
        Folder with ``motions/``, ``splits/`` and (optionally) ``ignore_list.txt``; a missing
        ignore list means nothing is ignored.
    music_dir : str or PathLike
        Folder with ``<music id>.wav`` (or .mp3/.flac/.ogg).

    Notes
    -----
    The ignore list is dropped from ``train`` only by default; ``val`` and ``test`` are used
    as listed, which is the reference evaluation protocol (Bailando/EDGE).
    """

    def __init__(self, root: str | os.PathLike, music_dir: str | os.PathLike) -> None:
        self.root = Path(root)
        self.music_dir = Path(music_dir)
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: AIST++ folder not found")
        self.motion_dir = self.root / "motions"
        self.split_dir = self.root / "splits"
        for sub in (self.motion_dir, self.split_dir):
            if not sub.is_dir():
                raise DatasetError(
                    f"{sub}: missing; an AIST++ folder has motions/ and splits/ "
                    f"(plus ignore_list.txt)"
                )
        if not self.music_dir.is_dir():
            raise DatasetError(f"{self.music_dir}: music folder not found")
        self._splits: dict[str, list[str]] = {}

    @property
    def ignore_list(self) -> list[str]:
        """Sorted names from ``ignore_list.txt`` (root or splits/), empty if there is none."""
        for candidate in (self.root / "ignore_list.txt", self.split_dir / "ignore_list.txt"):
            if candidate.is_file():
                return sorted(set(_read_name_list(candidate)))
        return []

    def split_path(self, split: str) -> Path:
        if split not in SPLIT_FILES:
            raise DatasetError(f"split {split!r}: expected one of {list(SPLITS)}")
        return self.split_dir / SPLIT_FILES[split]

    def sequences(self, split: str, *, drop_ignored: bool | None = None) -> list[str]:
        """Sequence names of a split, in file order, each checked to have a motion file.

        Parameters
        ----------
        split : {"train", "val", "test"}
        drop_ignored : bool or None
            Remove names on the ignore list. ``None`` (default) drops them from ``train`` only.
        """
        if split not in self._splits:
            path = self.split_path(split)
            if not path.is_file():
                raise DatasetError(f"{path}: split file not found")
            names = list(dict.fromkeys(_read_name_list(path)))  # drop duplicates, keep order
            for name in names:
                try:
                    parse_sequence_name(name)
                except DatasetError as exc:
                    raise DatasetError(f"{path}: {exc}") from None
                if not self.motion_path(name).is_file():
                    raise DatasetError(
                        f"{path}: lists sequence {name} but {self.motion_path(name)} does not exist"
                    )
            self._splits[split] = names
        names = self._splits[split]
        if drop_ignored is None:
            drop_ignored = split == "train"
        if drop_ignored:
            ignored = set(self.ignore_list)
            names = [n for n in names if n not in ignored]
        return list(names)

    def motion_path(self, seq: str) -> Path:
        return self.motion_dir / f"{seq}.pkl"

    def load_motion(self, seq: str) -> Motion:
        return load_motion(self.motion_path(seq))

    def music_id(self, seq: str) -> str:
        return parse_sequence_name(seq).music_id

    def check(self, seq: str) -> None:
        """Its music exists (the motion file was checked when the split was read)."""
        self.music_path(seq)

    def seed_source(self, seq: str) -> Path:
        """What ``generate(seed_motion=...)`` reads to start from this sequence's first 2 s."""
        return self.motion_path(seq)

    def music_start(self, seq: str) -> float:
        """AIST++ music and motion start together."""
        return 0.0

    def motion(self, seq: str, *, fps: int) -> tuple[np.ndarray, np.ndarray, int]:
        """``(bones, root, motion_frames)`` at ``fps``: every ``60 // fps``-th frame, SMPL FK."""
        motion = downsample_motion(self.load_motion(seq), fps=fps)
        bones, root = motion_to_bones(motion)
        return bones, root, motion.n_frames

    def music_path(self, seq: str) -> Path:
        """The music file of a sequence (its 5th name field); DatasetError naming it if absent."""
        music_id = self.music_id(seq)
        for ext in MUSIC_EXTENSIONS:
            candidate = self.music_dir / f"{music_id}{ext}"
            if candidate.is_file():
                return candidate
        raise DatasetError(
            f"{self.music_dir / (music_id + '.wav')}: music file of sequence {seq} not found "
            f"(also looked for {', '.join(MUSIC_EXTENSIONS[1:])}); AIST++ music comes from the "
            f"AIST Dance DB as a separate download"
        )
