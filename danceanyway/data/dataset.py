"""Torch dataset of training clips sliced from a prepared cache.

Items follow docs/design/contracts.md "Batch dict" (T = clip_frames, B = max_beats)::

    bones (T, 23, 3) f32   root (T, 3) f32   mfcc (T, 3*n_mfcc) f32   chroma (T, 12) f32
    onset (T,) f32         beat_frames (B,) i64   beat_mask (B,) bool   seed_beat_mask (B,) bool
    seq str                start int (frame of the clip in its sequence)

Every sequence's arrays are read once, at construction; items are slices of them, so audio is
never re-extracted and an epoch costs no disk reads.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from torch.utils.data import Dataset

from ..audio import clip_beats
from ..config import AudioConfig, ClipConfig
from ..errors import DatasetError
from ..genres import AUTO, genre_index
from .aist import SPLITS
from .cache import entry_path, load_entry, read_cache_index

__all__ = ["ClipDataset", "count_clips", "read_cache_index", "split_sequences"]

#: ``balance_genres``: a genre's clips are repeated up to this share of the largest genre's,
#: at most MAX_REPEAT times (a genre of a few short clips is not learnt by heart).
GENRE_BALANCE = 0.15
MAX_REPEAT = 8

_ARRAYS = ("bones", "root", "mfcc", "chroma", "onset", "beats")


def _balanced(items: list[tuple[int, int]], genres: list[int]) -> list[tuple[int, int]]:
    """``items`` with every small genre's clips repeated (ClipDataset's ``balance_genres``)."""
    per_genre: dict[int, int] = {}
    for slot, _ in items:
        per_genre[genres[slot]] = per_genre.get(genres[slot], 0) + 1
    if not per_genre:
        return items
    largest = max(per_genre.values())
    repeat = {g: min(MAX_REPEAT, max(1, round(GENRE_BALANCE * largest / n))) for g, n in per_genre.items()}
    return [item for item in items for _ in range(repeat[genres[item[0]]])]


def count_clips(frames: int, *, clip: ClipConfig) -> int:
    """Clips of ``clip.clip_frames`` at stride ``clip.stride_frames`` in ``frames`` frames.

    ``floor((frames - T) / stride) + 1`` for ``frames >= T``, else 0.
    """
    if frames < clip.clip_frames:
        return 0
    return (frames - clip.clip_frames) // clip.stride_frames + 1


def split_sequences(index: dict[str, Any], split: str, *,
                    drop_ignored: bool | None = None) -> list[str]:
    """Names of ``split`` in a cache index; the ignore list is dropped from train by default."""
    if split not in SPLITS:
        raise DatasetError(f"split {split!r}: expected one of {list(SPLITS)}")
    names = list(index["splits"].get(split, []))
    if drop_ignored is None:
        drop_ignored = split == "train"
    if drop_ignored:
        ignored = set(index["ignore"])
        names = [n for n in names if n not in ignored]
    return names


class ClipDataset(Dataset):
    """Every ``clip_frames`` window at stride ``stride_frames`` of a cache split.

    Parameters
    ----------
    cache_dir : str or PathLike
        A folder written by :func:`danceanyway.data.prepare_cache`.
    split : {"train", "val", "test"}
        Which split; the ignore list is dropped from ``train``.
    clip : ClipConfig
        Window length, stride and beat slots.
    sequences : sequence of str, optional
        Use exactly these sequences of the cache instead of the split's.
    balance_genres : bool
        Repeat the clips of a genre that has fewer than :data:`GENRE_BALANCE` times the clips of
        the largest genre, up to about that share and at most :data:`MAX_REPEAT` times (street
        genres' short clips beside ballroom's long sequences, docs/design/genres.md).

    Attributes
    ----------
    sequences : list of str
        Sequences that yield at least one clip.
    skipped : list of str
        Sequences shorter than one clip (``len(skipped)`` is the count).
    audio_config : AudioConfig
        The cache's feature settings.
    """

    def __init__(self, cache_dir: str | os.PathLike, split: str, *, clip: ClipConfig = ClipConfig(),
                 sequences: Sequence[str] | None = None, balance_genres: bool = False) -> None:
        self.cache_dir = Path(cache_dir)
        self.split = split
        self.clip = clip
        index = read_cache_index(self.cache_dir)
        self.audio_config = AudioConfig.from_dict(index["audio_config"])
        if sequences is None:
            names = split_sequences(index, split)
        else:
            names = list(sequences)
            unknown = [n for n in names if n not in index["sequences"]]
            if unknown:
                raise DatasetError(
                    f"{self.cache_dir / 'index.json'}: sequences {unknown} are not in the cache"
                )
        self.sequences: list[str] = []
        self.skipped: list[str] = []
        self._arrays: list[dict[str, np.ndarray]] = []
        self._items: list[tuple[int, int]] = []  # (sequence slot, start frame)
        self._genres: list[int] = []  # per slot: danceanyway.genres' index, AUTO if unknown
        self._own_music: list[bool] = []  # per slot: danced to its own song (the music says the genre)
        for name in names:
            frames = int(index["sequences"][name]["frames"])
            n_clips = count_clips(frames, clip=clip)
            if n_clips == 0:
                self.skipped.append(name)
                continue
            arrays = load_entry(entry_path(self.cache_dir, name), audio_config=self.audio_config)
            if arrays["bones"].shape[0] != frames:
                raise DatasetError(
                    f"{entry_path(self.cache_dir, name)}: has {arrays['bones'].shape[0]} frames, "
                    f"index.json says {frames}; prepare the cache again"
                )
            slot = len(self._arrays)
            self._arrays.append({k: arrays[k] for k in _ARRAYS})
            self.sequences.append(name)
            genre = index["sequences"][name].get("genre")
            self._genres.append(AUTO if genre is None else genre_index(genre))
            self._own_music.append(bool(index["sequences"][name].get("own_music", True)))
            self._items.extend((slot, i * clip.stride_frames) for i in range(n_clips))
        if balance_genres:
            self._items = _balanced(self._items, self._genres)

    def __len__(self) -> int:
        return len(self._items)

    def genre_of(self, i: int) -> int:
        """The ``danceanyway.genres`` index of clip ``i``'s sequence (AUTO if the cache has none)."""
        return self._genres[self._items[i][0]]

    def feature_stats(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per-channel mean and std of ``mfcc`` and ``chroma`` over every frame of the split."""
        out = {}
        for key in ("mfcc", "chroma"):
            frames = np.concatenate([a[key] for a in self._arrays], axis=0).astype(np.float64)
            out[key] = (frames.mean(axis=0), frames.std(axis=0))
        return out

    def __getitem__(self, i: int) -> dict[str, Any]:

        if not -len(self) <= i < len(self):
            raise IndexError(f"clip {i} out of range for {len(self)} clips")
        slot, start = self._items[i]
        arrays = self._arrays[slot]
        window = slice(start, start + self.clip.clip_frames)
        slots = clip_beats(arrays["beats"], start=start, clip=self.clip)
        item: dict[str, Any] = {
            key: torch.from_numpy(arrays[key][window].copy())  # never alias the cache
            for key in ("bones", "root", "mfcc", "chroma", "onset")
        }
        item["beat_frames"] = torch.as_tensor(np.asarray(slots["beat_frames"], dtype=np.int64))
        item["beat_mask"] = torch.as_tensor(np.asarray(slots["beat_mask"], dtype=bool))
        item["seed_beat_mask"] = torch.as_tensor(np.asarray(slots["seed_beat_mask"], dtype=bool))
        item["genre"] = torch.tensor(self._genres[slot], dtype=torch.int64)
        item["own_music"] = torch.tensor(self._own_music[slot])
        item["seq"] = self.sequences[slot]
        item["start"] = start
        return item

    def sequence_arrays(self, seq: str) -> dict[str, np.ndarray]:
        """The whole cached sequence (read-only views), e.g. for seed banks or evaluation."""
        try:
            arrays = self._arrays[self.sequences.index(seq)]
        except ValueError:
            raise DatasetError(
                f"sequence {seq!r}: not among this dataset's {len(self.sequences)} sequences"
            ) from None
        return dict(arrays)
