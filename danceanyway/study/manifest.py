"""``study create``: the songs, the blinded media and the manifest of a perceptual study.

Layout of ``STUDY/``::

    manifest.json          songs, items (opaque id -> song, method), settings; never served
    media/<id>.html        one viewer page per dance (the dance and its music, no names)
    answers.sqlite         created by ``study serve``

Every participant later sees every song's dances (each method, and the ground truth when given)
in an order of their own; ids are random, so neither the page nor its address says which
method made a dance.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import secrets
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, DatasetError
from ..io import atomic_write_text, read_json
from ..metrics.evaluate import find_music, list_motion_files
from ..motion import read_motion
from ..viewer import dance_for_viewer, write_page

MANIFEST = "manifest.json"
MEDIA = "media"
GROUND_TRUTH = "Ground Truth"
MANIFEST_VERSION = 1


def create_study(study: str | os.PathLike, *, methods: dict[str, str | os.PathLike], music: str | os.PathLike,
                 gt: str | os.PathLike | None = None, songs: int = 8, seconds: float = 20.0, seed: int = 0,
                 min_watch: float | None = None, progress: bool = False) -> dict[str, Any]:
    """Write a study (module docstring) and return its manifest.

    Parameters
    ----------
    methods : {name: folder}
        Each folder holds one motion per song, named after the song (``<song>.npz``, ...).
    music : folder
        The songs (``<song>.wav`` or AIST++ music ids, as ``metrics`` finds them).
    gt : folder, optional
        The ground-truth dances, shown as one more item per song.
    songs, seconds, seed
        How many songs (drawn with ``seed`` from those every method has), and the seconds of
        each dance shown.
    min_watch : float, optional
        Seconds of a dance a participant must have played for the answer to count (default: half
        of ``seconds``); answers below it mark the participant as failed.
    """
    study = Path(study)
    seconds = _in_range(seconds, name="--seconds", lo=1.0, hi=600.0)
    if min_watch is not None:
        min_watch = _in_range(min_watch, name="--min-watch", lo=0.0, hi=seconds)
    if isinstance(songs, bool) or not isinstance(songs, int) or songs < 1:
        raise ConfigError(f"--songs {songs!r}: expected a positive number of songs")
    if (study / MANIFEST).exists():
        raise ConfigError(f"{study}: already holds a study ({MANIFEST}); use another folder")
    folders = _check_folders(methods, gt=gt, music=music)
    chosen = _pick_songs(folders, music=Path(music), songs=songs, seed=seed)
    manifest: dict[str, Any] = {
        "version": MANIFEST_VERSION, "seed": int(seed), "seconds": float(seconds),
        "methods": [*methods, *([GROUND_TRUTH] if gt is not None else [])], "songs": [],
    }
    manifest["songs"], shortest = _write_songs(study, chosen, folders, music=music, seconds=float(seconds),
                                               rng=np.random.default_rng(seed))
    # a short dance (a ground truth of 8 s in a 20 s study) can only be watched for its length
    wanted = seconds / 2 if min_watch is None else float(min_watch)
    manifest["min_watch"] = float(min(wanted, 0.9 * shortest))
    atomic_write_text(study / MANIFEST, json.dumps(manifest, indent=1) + "\n")  # last: the study is whole
    return manifest


def _write_songs(study: Path, chosen: list[str], folders: dict[str, Any], *, music: Any, seconds: float,
                 rng: np.random.Generator) -> tuple[list[dict[str, Any]], float]:
    """Every song's blinded viewer pages; the songs' items and the shortest dance's seconds.

    All or none: if one dance fails, the pages this call wrote are removed again, so a failed
    ``create`` leaves no orphan media and a rerun starts clean.
    """
    songs, shortest, written = [], seconds, []
    try:
        for song in chosen:
            items = []
            # in a random order: a page's file time must not tell which method comes last
            for method in rng.permutation(list(folders)).tolist():
                item = secrets.token_hex(8)
                page = study / MEDIA / f"{item}.html"
                length = _write_media(page, folders[method][song], music=find_music(song, music), seconds=seconds)
                written.append(page)
                shortest = min(shortest, length)
                items.append({"id": item, "method": method})
            songs.append({"song": song, "items": sorted(items, key=lambda it: it["id"])})
    except BaseException:
        for page in written:
            page.unlink(missing_ok=True)
        raise
    return songs, shortest


def load_manifest(study: str | os.PathLike) -> dict[str, Any]:
    """The manifest of ``study``; DatasetError naming the folder if it is not a study."""
    path = Path(study) / MANIFEST
    manifest = read_json(path, what="study manifest",
                         missing="not found: not a study folder (run `danceanyway study create`)")
    if not isinstance(manifest, dict) or manifest.get("version") != MANIFEST_VERSION or not manifest.get("songs"):
        raise DatasetError(f"{path}: not a study manifest of this version")
    return manifest


def item_index(manifest: dict[str, Any]) -> dict[str, tuple[str, str]]:
    """item id -> (song, method)."""
    return {it["id"]: (s["song"], it["method"]) for s in manifest["songs"] for it in s["items"]}


def _check_folders(methods: dict[str, Any], *, gt: Any, music: Any) -> dict[str, dict[str, Path]]:
    if not methods:
        raise ConfigError("study create: give at least one --method NAME=DIR")
    if GROUND_TRUTH in methods:
        raise ConfigError(f"--method {GROUND_TRUTH!r}: the name is kept for --gt")
    if not Path(music).is_dir():
        raise DatasetError(f"{music}: music folder not found")
    folders = {name: {p.stem: p for p in list_motion_files(d)} for name, d in methods.items()}
    if gt is not None:
        folders[GROUND_TRUTH] = {p.stem: p for p in list_motion_files(gt)}
    return folders


def _pick_songs(folders: dict[str, dict[str, Path]], *, music: Path, songs: int, seed: int) -> list[str]:
    if not isinstance(songs, int) or songs < 1:
        raise ConfigError(f"--songs {songs!r}: expected a positive number of songs")
    names = set.intersection(*(set(files) for files in folders.values()))
    for method, files in folders.items():
        missing = sorted(set().union(*(set(f) for f in folders.values())) - set(files))
        if missing and len(names) < songs:
            raise DatasetError(f"method {method}: no dance for song(s) {', '.join(missing[:5])}")
    if len(names) < songs:
        raise DatasetError(f"only {len(names)} song(s) have a dance from every method; --songs {songs} asks for more")
    for name in sorted(names):
        find_music(name, music)  # every chosen song must be playable
    rng = np.random.default_rng(seed)
    return sorted(rng.choice(sorted(names), size=songs, replace=False).tolist())


def _write_media(path: Path, source: Path, *, music: Path, seconds: float) -> float:
    """One dance's page, its first ``seconds``, with the song from where the dance starts in it
    (a dance npz's ``metadata.start``, a DWM folder's capture start; else 0). Returns its seconds."""
    motion = read_motion(source, fps=60, min_frames=2)
    shown = dance_for_viewer(motion, label="")
    frames = max(1, int(round(seconds * motion.fps)))
    dance = dataclasses.replace(shown, joints=shown.joints[:frames],
                                beat_times=shown.beat_times[shown.beat_times < frames / motion.fps])
    write_page(path, [dance], title="Dance", music=music, music_start=shown.music_start)
    return len(dance.joints) / dance.fps


def _in_range(value: Any, *, name: str, lo: float, hi: float) -> float:
    """``value`` as a float in ``[lo, hi]``; ConfigError naming the option otherwise (NaN too)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not lo <= value <= hi:
        raise ConfigError(f"{name} {value!r}: expected a number of seconds from {lo:g} to {hi:g}")
    return float(value)
