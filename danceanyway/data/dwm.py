"""Dance with Melody (Tang, Jia & Mao, ACM MM 2018) as a dataset: the split and the cache protocol.

Reading a sequence folder (layout, markers -> SMPL-24 joints, the rigid skeleton, the floor) is
the motion layer's: :mod:`danceanyway.motion.formats.dwm`. This module decides which sequences
train, validate and test, and gives ``prepare_cache`` and ``evaluate`` what they ask of a
dataset (``sequences``, ``music_path``, ``music_start``, ``seed_source``, ``motion``).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from ..errors import DatasetError
from ..genres import parse_genre
from ..skeleton import SMPL_FPS, bones_to_joints
from .registry import DatasetKind
from ..motion.formats.dwm import (
    DWM_FPS, DWM_GENRES, SEQUENCE_RE, DwmSequence, genre_of, read_sequence, sequence_bones,
)

__all__ = ["DWM_FPS", "DwmDataset", "DwmSequence", "split_for_genre"]

# Split shares per genre (rounded, see split_for_genre): docs/design/data.md, "Data: Dance with Melody".
TEST_SHARE = 0.15
VAL_SHARE = 0.10


def split_for_genre(names: list[str]) -> dict[str, list[str]]:
    """Deterministic split of one genre's sequences.

    The sequences are ordered by the sha256 of their names (a fixed shuffle that does not
    depend on which other sequences exist); the first ``round(0.15 n)`` (at least 1 when
    n >= 2) are test, the next ``round(0.10 n)`` are val, the rest train.
    """
    ordered = sorted(names, key=lambda s: hashlib.sha256(s.encode()).hexdigest())
    n = len(ordered)
    n_test = max(1, round(TEST_SHARE * n)) if n >= 2 else 0
    n_val = round(VAL_SHARE * n) if n - n_test >= 3 else 0
    return {"test": sorted(ordered[:n_test]), "val": sorted(ordered[n_test:n_test + n_val]),
            "train": sorted(ordered[n_test + n_val:])}


class DwmDataset:
    """A Dance-with-Melody folder: ``DANCE_<G>_<N>/`` sequence folders.

    The split is stratified by genre (:func:`split_for_genre`); there is no ignore list. Each
    sequence has its own song, cut from ``start_position / 25`` s.
    """

    kind = "dwm"
    ignore_list: list[str] = []

    #: The sequences dance to their own songs: the music says the genre ("no genre" is trained on them).
    own_music = True

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: Dance-with-Melody folder not found")
        self.names = sorted(p.name for p in self.root.iterdir()
                            if p.is_dir() and SEQUENCE_RE.match(p.name))
        if not self.names:
            raise DatasetError(f"{self.root}: no DANCE_<G>_<N> sequence folders; is this the "
                               f"Dance-with-Melody folder?")
        self._splits: dict[str, list[str]] = {"train": [], "val": [], "test": []}
        for genre in DWM_GENRES:
            part = split_for_genre([n for n in self.names if genre_of(n) == genre])
            for split, names in part.items():
                self._splits[split].extend(names)
        self._loaded: dict[str, DwmSequence] = {}

    def sequences(self, split: str, *, drop_ignored: bool | None = None) -> list[str]:
        if split not in self._splits:
            raise DatasetError(f"split {split!r}: expected one of {list(self._splits)}")
        return list(self._splits[split])

    def load(self, seq: str) -> DwmSequence:
        if seq not in self._loaded:
            self._loaded = {seq: read_sequence(self.root / seq)}  # keep one: sequences are big
        return self._loaded[seq]

    def music_id(self, seq: str) -> str:
        return seq

    def genre(self, seq: str) -> str:
        return parse_genre(genre_of(seq))

    def seed_source(self, seq: str) -> Path:
        """What ``generate(seed_motion=...)`` reads to start from this sequence's first 2 s."""
        return self.root / seq

    def music_path(self, seq: str) -> Path:
        return self.root / seq / "audio.mp3"

    def music_start(self, seq: str) -> float:
        return self.load(seq).music_start

    def motion(self, seq: str, *, fps: int) -> tuple[np.ndarray, np.ndarray, int]:
        """``(bones, root, motion_frames)`` at ``fps`` (see :func:`sequence_bones`)."""
        bones, root = sequence_bones(self.load(seq), fps=fps, floor="track")
        return bones, root, int(bones.shape[0])

    def reference_sequences(self) -> list[str]:
        """The protocol's ground-truth reference set: every sequence of the folder."""
        return list(self.names)

    def gt_joints(self, seq: str) -> np.ndarray:
        """Ground-truth joints (T, 24, 3) at 60 fps: the cache's rigid SMPL-24 skeleton,
        resampled from 25 fps."""
        bones, root, _ = self.motion(seq, fps=SMPL_FPS)  # the protocol's rate, AIST++'s own
        return bones_to_joints(bones, root)


DATASET = DatasetKind(
    name="dwm", title="dance-with-melody", evaluable=True, open=lambda values, opened, out_dir: DwmDataset(values["dwm"]),
    reference="every Dance-with-Melody sequence, full length",
    options={"dwm": "Dance-with-Melody folder of DANCE_<G>_<N>/ sequences (audio.mp3, config.json, "
                    "skeletons.json); split stratified by genre"})
