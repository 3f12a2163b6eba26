"""The training cache: AIST++ motions and their music, preprocessed once at the model rate.

Layout (docs/design/contracts.md, "Cache"; decisions in docs/design/data.md)::

    CACHE/index.json        format, version, audio_config, splits, ignore, sequences
                            (each: frames, music, motion_frames, audio_frames, genre)
    CACHE/seqs/<seq>.npz    bones (T, 23, 3) f32, root (T, 3) f32, mfcc (T, 3*n_mfcc) f32,
                            chroma (T, n_chroma) f32, onset (T,) f32, beats (nb,) i64
                            + audio_config (JSON string), motion_frames, audio_frames

T of a sequence is ``min(motion frames at fps, audio frames)``: the song may outlast the dance
(or the other way round), and both are cropped to the shorter. Every file is written atomically
and index.json last, so an interrupted run leaves only complete entries and a rerun resumes.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from tqdm.auto import tqdm

from ..audio import load_features
from ..config import AudioConfig
from ..errors import DatasetError
from ..io import atomic_path, atomic_write_text, check_out_folder, remove_stale_temps, removed_if_new_on_error
from .aist import SPLITS
from .registry import open_datasets

#: Where ``prepare --motionmind`` keeps the clips' synthesised tracks, inside the cache.

CACHE_FORMAT = "danceanyway-cache"
CACHE_VERSION = 1
INDEX_NAME = "index.json"
SEQ_DIR = "seqs"
ARRAY_KEYS: tuple[str, ...] = ("bones", "root", "mfcc", "chroma", "onset", "beats")


@dataclass
class PrepareReport:
    """What :func:`prepare_cache` did: the index it wrote and which entries it (re)built."""

    cache_dir: Path
    index: dict[str, Any]
    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)


def entry_path(cache_dir: str | os.PathLike, seq: str) -> Path:
    return Path(cache_dir) / SEQ_DIR / f"{seq}.npz"


def _config_json(config: AudioConfig) -> str:
    return json.dumps(config.to_dict(), sort_keys=True)


def read_cache_index(cache_dir: str | os.PathLike) -> dict[str, Any]:
    """Read and check ``CACHE/index.json``.

    Raises
    ------
    DatasetError
        If the folder or index is missing (run ``danceanyway prepare``), not JSON, or not a
        danceanyway cache of a supported version.
    """
    cache_dir = Path(cache_dir)
    path = cache_dir / INDEX_NAME
    if not cache_dir.is_dir():
        raise DatasetError(
            f"{cache_dir}: cache folder not found (create it with danceanyway prepare)"
        )
    if not path.is_file():
        raise DatasetError(
            f"{path}: not found; {cache_dir} is not a finished cache "
            f"(run danceanyway prepare --out {cache_dir})"
        )
    try:
        index = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(index, dict) or index.get("format") != CACHE_FORMAT:
        found = index.get("format") if isinstance(index, dict) else type(index).__name__
        raise DatasetError(f"{path}: format is {found!r}, expected {CACHE_FORMAT!r}")
    if index.get("version") != CACHE_VERSION:
        raise DatasetError(
            f"{path}: cache version {index.get('version')!r}, this danceanyway reads version "
            f"{CACHE_VERSION}; prepare a new cache"
        )
    for key in ("audio_config", "splits", "ignore", "sequences"):
        if key not in index:
            raise DatasetError(f"{path}: missing key {key!r}")
    return index


def load_entry(path: str | os.PathLike, *, audio_config: AudioConfig) -> dict[str, np.ndarray]:
    """Read one ``seqs/<seq>.npz`` and check it is complete and consistent.

    Returns
    -------
    dict
        ``bones (T, 23, 3) f32, root (T, 3) f32, mfcc (T, 3*n_mfcc) f32, chroma (T, n_chroma) f32,
        onset (T,) f32, beats (nb,) i64`` with ``0 <= beats < T``.

    Raises
    ------
    DatasetError
        Naming the file: missing, unreadable, missing arrays, wrong shapes, or prepared with an
        audio config different from ``audio_config``.
    """
    path = Path(path)
    return _checked_entry(_read_entry(path), path, audio_config=audio_config)


def _read_entry(path: Path) -> dict[str, np.ndarray]:
    """Every array of a cache entry, read once; DatasetError naming the file."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except FileNotFoundError:
        raise DatasetError(f"{path}: cache entry not found (rerun danceanyway prepare)") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise DatasetError(f"{path}: unreadable cache entry ({exc})") from None


def _checked_entry(data: dict[str, np.ndarray], path: Path, *,
                   audio_config: AudioConfig) -> dict[str, np.ndarray]:
    """The checks of :func:`load_entry` on arrays already read."""
    missing = [k for k in ARRAY_KEYS + ("audio_config",) if k not in data]
    if missing:
        raise DatasetError(f"{path}: cache entry lacks arrays {missing}")
    stored = str(data.pop("audio_config"))
    if stored != _config_json(audio_config):
        raise DatasetError(
            f"{path}: prepared with audio config {stored}, expected {_config_json(audio_config)}"
        )
    n = data["bones"].shape[0]
    expected = {
        "bones": (n, 23, 3), "root": (n, 3), "mfcc": (n, audio_config.mfcc_channels),
        "chroma": (n, audio_config.n_chroma), "onset": (n,),
    }
    for key, shape in expected.items():
        if data[key].shape != shape:
            raise DatasetError(f"{path}: {key} has shape {data[key].shape}, expected {shape}")
        if not np.all(np.isfinite(data[key])):
            raise DatasetError(f"{path}: {key} has non-finite values")
        data[key] = data[key].astype(np.float32, copy=False)
    beats = data["beats"]
    if beats.ndim != 1 or not np.issubdtype(beats.dtype, np.integer):
        raise DatasetError(
            f"{path}: beats must be a 1-D integer array, got {beats.dtype} {beats.shape}"
        )
    if beats.size and (beats.min() < 0 or beats.max() >= n):
        raise DatasetError(
            f"{path}: beats must lie in [0, {n}), got [{beats.min()}, {beats.max()}]"
        )
    data["beats"] = beats.astype(np.int64, copy=False)
    return data


def _check_out_dir(out_dir: Path, audio_config: AudioConfig) -> None:
    check_out_folder(out_dir)
    if not (out_dir / INDEX_NAME).exists():
        return
    index = read_cache_index(out_dir)
    if index["audio_config"] != audio_config.to_dict():
        raise DatasetError(
            f"{out_dir}: prepared with audio config "
            f"{json.dumps(index['audio_config'], sort_keys=True)}, not {_config_json(audio_config)}; "
            f"use a new --out folder for a different config"
        )


def build_entry(bones: np.ndarray, root: np.ndarray, motion_frames: int, features: Any, *,
                audio_config: AudioConfig, where: str) -> dict[str, np.ndarray]:
    """Arrays of one cache entry from a motion at the model rate and its song's features.

    Parameters
    ----------
    bones, root : np.ndarray [shape=(n, 23, 3) / (n, 3)]
        The motion at ``audio_config.fps``, frame 0 at the song's frame 0.
    motion_frames : int
        Frames of the motion at that rate, before cropping to the song.
    features : AudioFeatures
        The song from the motion's first frame at ``audio_config.fps`` (``mfcc``, ``chroma``,
        ``onset``, ``beats``, ``n_frames``).
    where : str
        What to name in an error (the motion file or sequence).
    """
    n_audio = int(features.n_frames)
    n = min(int(bones.shape[0]), n_audio)
    if n == 0:
        raise DatasetError(f"{where}: its music has no audio frames; nothing to cache")
    beats = np.asarray(features.beats, dtype=np.int64)
    return {
        "bones": np.asarray(bones[:n], dtype=np.float32),
        "root": np.asarray(root[:n], dtype=np.float32),
        "mfcc": np.asarray(features.mfcc[:n], dtype=np.float32),
        "chroma": np.asarray(features.chroma[:n], dtype=np.float32),
        "onset": np.asarray(features.onset[:n], dtype=np.float32),
        "beats": beats[(beats >= 0) & (beats < n)],
        "audio_config": np.array(_config_json(audio_config)),
        "motion_frames": np.array(motion_frames, dtype=np.int64),
        "audio_frames": np.array(n_audio, dtype=np.int64),
    }


def _write_entry(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)


def prepare_cache(out_dir: str | os.PathLike, sources: Mapping[str, Any], *,
                  audio_config: AudioConfig = AudioConfig(), progress: bool = True) -> PrepareReport:
    """Preprocess every sequence of the given datasets' splits into one cache ``out_dir``.

    1. check inputs: splits, motion and music files, an existing cache's audio config;
    2. for each sequence without a valid entry: its motion at the model rate (AIST++: every
       ``60 // fps``-th frame, FK with SMPL's J0; Dance with Melody: markers -> SMPL joints,
       resampled from 25 fps); music features once per song (from the motion's first frame);
       crop both to the shorter; write ``seqs/<seq>.npz`` atomically;
    3. write ``index.json`` last, the splits of all datasets merged.

    Parameters
    ----------
    out_dir : str or PathLike
        Cache folder, created if needed. Rerunning resumes: valid entries are kept.
    sources : mapping
        The datasets' options by name (:func:`~danceanyway.data.registry.dataset_options`):
        ``{"aist": DIR, "music": DIR}`` for AIST++ and its songs, ``{"dwm": DIR}`` for
        Dance with Melody (split stratified by genre), ``{"motionmind": DIR}`` for AIST++
        MotionMind clips (split stratified by genre; their music is synthesised at each clip's
        tempo and beat phase into ``out_dir/motionmind_music/``), any of them together.
    audio_config : AudioConfig
        Feature settings; must equal those of an existing cache in ``out_dir``.
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    PrepareReport

    Raises
    ------
    DatasetError
        For an inconsistent dataset (missing split, motion or music file) or a cache prepared
        with another audio config.
    MotionFormatError, AudioError
        For an unreadable motion or music file (naming it).

    A new ``out_dir`` is removed again if its input turns out bad (a MotionMind clip's track is
    synthesised while the clips are read, so a bad clip after a good one would leave it behind).
    """
    with removed_if_new_on_error(out_dir) as folder:
        return _prepare(folder, sources, audio_config=audio_config, progress=progress)


def _prepare(out_dir: Path, sources: Mapping[str, Any], *, audio_config: AudioConfig,
             progress: bool) -> PrepareReport:
    """:func:`prepare_cache`'s steps, in its ``out_dir``."""
    datasets = open_datasets(sources, out_dir=out_dir)
    splits, owner = _merged_splits(datasets)
    ordered = list(dict.fromkeys(seq for s in SPLITS for seq in splits[s]))
    _check_out_dir(out_dir, audio_config)
    # Every entry kept from an earlier run opened once, every other sequence read and checked
    # once, before anything is written.
    kept = {seq: _kept_entry(entry_path(out_dir, seq), audio_config) for seq in ordered}
    sources = {seq: _read_source(owner[seq], seq, audio_config)
               for seq in tqdm(ordered, desc="read", unit="seq", disable=not progress) if kept[seq] is None}
    remove_stale_temps(out_dir / SEQ_DIR)  # a killed run's (SIGKILL, power loss)
    report = PrepareReport(cache_dir=out_dir, index={})
    song_features: dict[Any, Any] = {}  # many sequences share a song: extract it once
    sequences: dict[str, dict[str, Any]] = {}
    for seq in tqdm(ordered, desc="prepare", unit="seq", disable=not progress):
        entry = kept[seq]
        if entry is None:
            entry = _new_entry(sources.pop(seq), seq, audio_config, song_features)
            _write_entry(entry_path(out_dir, seq), entry)
            report.written.append(seq)
        else:
            report.skipped.append(seq)
        sequences[seq] = {"frames": int(entry["bones"].shape[0]), "music": owner[seq].music_id(seq),
                          "motion_frames": int(entry["motion_frames"]),
                          "audio_frames": int(entry["audio_frames"])}
        genre = owner[seq].genre(seq)
        if genre is not None:  # the genre input of training (danceanyway.genres)
            sequences[seq]["genre"] = genre
            sequences[seq]["own_music"] = owner[seq].own_music  # False: training never hides it
    # the index last: its presence means every listed entry is complete
    report.index = {
        "format": CACHE_FORMAT, "version": CACHE_VERSION, "audio_config": audio_config.to_dict(),
        "splits": splits, "ignore": sorted(name for d in datasets for name in d.ignore_list),
        "sequences": sequences,
    }
    atomic_write_text(out_dir / INDEX_NAME, json.dumps(report.index, indent=1, sort_keys=True))
    return report


def _merged_splits(datasets: list[Any]) -> tuple[dict[str, list[str]], dict[str, Any]]:
    """The splits of all datasets merged, and which dataset each sequence comes from."""
    splits: dict[str, list[str]] = {s: [] for s in SPLITS}
    owner: dict[str, Any] = {}
    for dataset in datasets:
        for s in SPLITS:
            for seq in dataset.sequences(s, drop_ignored=False):
                if owner.setdefault(seq, dataset) is not dataset:
                    raise DatasetError(f"sequence {seq}: in two datasets; cache them separately")
                splits[s].append(seq)
    return splits, owner


def _kept_entry(path: Path, audio_config: AudioConfig) -> dict[str, Any] | None:
    """The valid entry at ``path`` (to resume), or None if it is missing or damaged; the file is
    opened once."""
    if not path.exists():
        return None
    try:
        data = _read_entry(path)
    except DatasetError:
        return None  # damaged (not by this package's atomic writes): rebuild it
    if "audio_config" in data and str(data["audio_config"]) != _config_json(audio_config):
        raise DatasetError(f"{path}: prepared with a different audio config than {_config_json(audio_config)}; "
                           f"use a new --out folder for a different config")
    try:
        entry = _checked_entry(data, path, audio_config=audio_config)
    except DatasetError:
        return None
    return entry if {"motion_frames", "audio_frames"} <= set(entry) else None


@dataclass
class _Source:
    """What a new cache entry is made of, read and checked once, before anything is written."""

    bones: np.ndarray
    root: np.ndarray
    motion_frames: int
    song: tuple[Path, float]  # (music file, start in seconds)


def _read_source(dataset: Any, seq: str, audio_config: AudioConfig) -> _Source:
    """A sequence's motion at the model rate and its song; the dataset's errors name the file."""
    bones, root, motion_frames = dataset.motion(seq, fps=audio_config.fps)
    return _Source(bones=bones, root=root, motion_frames=motion_frames,
                   song=(dataset.music_path(seq), dataset.music_start(seq)))


def _new_entry(source: _Source, seq: str, audio_config: AudioConfig, song_features: dict[Any, Any]) -> dict[str, Any]:
    """A sequence's motion and its song's features, cropped to the shorter."""
    if source.song not in song_features:
        song_features[source.song] = load_features(source.song[0], config=audio_config, start=source.song[1])
    return build_entry(source.bones, source.root, source.motion_frames, song_features[source.song],
                       audio_config=audio_config, where=seq)