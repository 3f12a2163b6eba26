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

import dataclasses
import os
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError, DatasetError
from ..genres import parse_genre
from ..motion import SMPL_FPS, Motion
from ..motion.formats.pkl import read_aist
from ..skeleton import joints_to_bones
from .registry import DatasetKind

AIST_FPS = SMPL_FPS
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


# --------------------------------------------------------------------------------------------
# Motion files (read by the motion layer: danceanyway.motion.formats.pkl)


def downsample_motion(motion: Motion, *, fps: int) -> Motion:
    """Keep every ``motion.fps // fps``-th frame, starting at frame 0.

    Frame i of the result is the captured pose at time i / fps exactly, which is what the
    audio frame i (centred at i * hop / sample_rate = i / fps) describes. Picking frames keeps
    every pose a real, rigid SMPL pose; averaging would blur rotations and shrink bones.
    """
    if fps <= 0 or int(motion.fps) % fps != 0:
        raise DatasetError(
            f"fps={fps}: the motion's {motion.fps} fps must be an integer multiple of it"
        )
    step = int(motion.fps) // fps
    return dataclasses.replace(motion, rotations=motion.rotations[::step], trans=motion.trans[::step],
                               fps=fps)


def motion_to_bones(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Unit bone directions and pelvis trajectory of a motion, at the motion's own rate.

    The pelvis is placed as the SMPL model places it (``trans + SMPL_J0``) because the AIST++
    metric features were computed on SMPL-model joints.

    Returns
    -------
    bones : np.ndarray [shape=(n, 23, 3), float64]
    root : np.ndarray [shape=(n, 3), float64], metres
    """
    return joints_to_bones(motion.joints)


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

    kind = "aist"
    #: The sequences dance to their own songs: the music says the genre ("no genre" is trained on them).
    own_music = True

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

    def genre(self, seq: str) -> str | None:
        """The genre of a sequence's name (``danceanyway.genres``), None for a code outside them."""
        try:
            return parse_genre(parse_sequence_name(seq).genre)
        except ConfigError:
            return None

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

    def reference_sequences(self) -> list[str]:
        """The protocol's ground-truth reference set: every motion in ``motions/`` minus the
        ignore list, those in no crossmodal split too (REFERENCE §4), sorted by name."""
        ignored = set(self.ignore_list)
        names = []
        for path in sorted(self.motion_dir.glob("*.pkl")):
            try:
                parse_sequence_name(path.stem)
            except DatasetError as exc:
                raise DatasetError(f"{path}: not an AIST++ motion name ({exc})") from None
            if path.stem not in ignored:
                names.append(path.stem)
        return names

    def gt_joints(self, seq: str) -> np.ndarray:
        """Ground-truth joints (T, 24, 3) at 60 fps, SMPL-model pelvis (``add_j0=True``)."""
        return self.load_motion(seq).joints

    def load_motion(self, seq: str) -> Motion:
        """The sequence's motion pickle: rotations, trans (metres, no J0), 60 fps."""
        return read_aist(self.motion_path(seq))

    def music_id(self, seq: str) -> str:
        return parse_sequence_name(seq).music_id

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


def _open(values, opened, out_dir) -> AistDataset:
    if values.get("music") is None:
        raise DatasetError(f"{values['aist']}: an AIST++ folder needs its music folder (--music)")
    return AistDataset(values["aist"], values["music"])


DATASET = DatasetKind(
    name="aist", title="aist++", evaluable=True, open=_open, eval_splits="test+val",
    reference="every motion in motions/ minus ignore_list.txt, full length",
    options={"aist": "AIST++ folder with motions/, splits/ and ignore_list.txt",
             "music": "folder of the AIST Dance DB songs (<music id>.wav); with --aist"})
