"""Data: the AIST++ reader, the preprocessing cache and the torch clip dataset.

``ClipDataset`` needs torch; it is imported lazily so the reader and cache stay numpy-only.
"""

from .aist import (
    AIST_FPS,
    GENRES,
    SPLITS,
    AistDataset,
    SequenceName,
    downsample_motion,
    motion_to_bones,
    parse_sequence_name,
)
from .cache import PrepareReport, load_entry, prepare_cache, read_cache_index

__all__ = [
    "AIST_FPS", "GENRES", "SPLITS", "AistDataset", "SequenceName", "downsample_motion",
    "motion_to_bones", "parse_sequence_name",
    "PrepareReport", "load_entry", "prepare_cache", "read_cache_index",
    "ClipDataset", "count_clips", "split_sequences",
]


def __getattr__(name: str):
    if name in ("ClipDataset", "count_clips", "split_sequences"):
        from . import dataset

        return getattr(dataset, name)
    raise AttributeError(f"module 'danceanyway.data' has no attribute {name!r}")
