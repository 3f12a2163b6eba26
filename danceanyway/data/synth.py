"""Write a procedural music + dance dataset in the exact AIST++ layout.

::

    OUT/motions/<seq>.pkl     smpl_poses (N, 72) f32, smpl_trans (N, 3) f32 (scaled), smpl_scaling (1,), smpl_loss
    OUT/wav/<music>.wav       one song per music id, shared by several sequences like AIST++
    OUT/splits/crossmodal_{train,val,test}.txt
    OUT/ignore_list.txt
    OUT/synth.json            what was generated (parameters and every file written)

Sequence names follow AIST++ (``gHO_sBM_cAll_d03_mHO2_ch05``) and song tempi follow its music
ids (``mHO<d>`` -> 110 + 5d BPM, other genres 80 + 10d). Everything derives from ``seed``:
the same seed writes byte-identical files. ``synth.json`` marks the folder as ours, so a
re-run may replace it; any other non-empty folder is refused unless ``overwrite``, and files
this module did not write are never deleted.
"""

from __future__ import annotations

import io
import json
import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import soundfile as sf
from tqdm import tqdm

from ..errors import ConfigError, OutputExistsError
from ..io import atomic_write_bytes, atomic_write_text, check_out_folder
from ..skeleton import SMPL_J0
from .synth_dance import FPS, GENRES, generate_dance
from .synth_music import SAMPLE_RATES, aist_music_bpm, synthesize_song

MARKER = "synth.json"
MARKER_FORMAT = "danceanyway-synth"
MARKER_VERSION = 1
_PICKLE_PROTOCOL = 4  # fixed, so files stay byte-identical across Python versions


@dataclass(frozen=True)
class SynthSummary:
    """What :func:`write_synthetic_dataset` wrote."""

    root: Path
    sequences: list[str]
    music: list[str]
    splits: dict[str, list[str]]
    ignore: list[str]
    seconds: float

    def line(self) -> str:
        return (f"wrote {len(self.sequences)} sequences ({len(self.music)} songs, "
                f"{self.seconds * len(self.sequences):.0f} s of dance) to {self.root}: "
                + ", ".join(f"{k} {len(v)}" for k, v in self.splits.items()))


def _wav_bytes(y: np.ndarray, sample_rate: int) -> bytes:

    buf = io.BytesIO()
    sf.write(buf, y, sample_rate, format="WAV", subtype="PCM_16")
    return buf.getvalue()


def write_example_song(path: str | os.PathLike, *, seconds: float = 20.0, seed: int = 0,
                       bpm: float = 110.0, sample_rate: int = 22050) -> Path:
    """Write one synthesised song (16-bit WAV) to ``path`` atomically, e.g. the bundled demo song.

    Parameters
    ----------
    path : str or PathLike
    seconds : float
        Length, > 0.
    seed : int
    bpm : float
        Tempo, in [60, 200].
    sample_rate : int
        22050 or 44100.

    Returns
    -------
    Path
    """
    song = synthesize_song(bpm=bpm, seconds=seconds, sample_rate=sample_rate,
                           rng=np.random.default_rng([seed, 7]))
    return atomic_write_bytes(path, _wav_bytes(song.waveform, song.sample_rate))


def _plan(*, sequences: int, rng: np.random.Generator) -> tuple[list[dict[str, Any]], list[str]]:
    """Sequence names, their songs and genres: about two sequences per song, like AIST++."""
    n_songs = max(1, (sequences + 1) // 2)
    music: list[str] = []
    while len(music) < n_songs:
        genre = GENRES[int(rng.integers(len(GENRES)))]
        mid = f"m{genre[1:]}{int(rng.integers(6))}"
        if mid not in music:
            music.append(mid)
        elif len(music) >= 6 * len(GENRES):  # pragma: no cover - more songs than AIST++ ids
            break
    seqs: list[dict[str, Any]] = []
    names: set[str] = set()
    for i in range(sequences):
        mid = music[i % len(music)]
        genre = "g" + mid[1:3]
        while True:
            situation = "sBM" if rng.random() < 0.6 else "sFM"
            name = (f"{genre}_{situation}_cAll_d{int(rng.integers(1, 31)):02d}_{mid}"
                    f"_ch{int(rng.integers(1, 11)):02d}")
            if name not in names:
                break
        names.add(name)
        seqs.append({"name": name, "music": mid, "genre": genre})
    return seqs, music


def _splits(names: list[str], rng: np.random.Generator) -> dict[str, list[str]]:
    order = [names[i] for i in rng.permutation(len(names))]
    n_val = max(1, round(0.1 * len(names)))
    n_test = max(1, round(0.1 * len(names)))
    return {
        "train": sorted(order[n_val + n_test:]),
        "val": sorted(order[:n_val]),
        "test": sorted(order[n_val:n_val + n_test]),
    }


def _check_destination(out: Path, *, overwrite: bool, settings: dict[str, Any]) -> list[str]:
    """Refuse a non-empty foreign folder, or another synthetic dataset (other seed, count or
    length), unless ``overwrite``; return the files a previous synth run wrote there.

    The same settings again write the same bytes, so a rerun (an interrupted one included) needs
    no ``overwrite``.
    """
    check_out_folder(out)
    if not out.exists() or not any(out.iterdir()):
        return []
    marker = out / MARKER
    previous: list[str] = []
    if marker.is_file():
        try:
            info = json.loads(marker.read_text(encoding="utf-8"))
            if info.get("format") == MARKER_FORMAT:
                previous = [str(f) for f in info.get("files", [])]
                theirs = {k: info.get(k) for k in settings}
                if theirs != settings and not overwrite:
                    raise OutputExistsError(
                        f"{out}: holds another synthetic dataset (seed {theirs['seed']}, {theirs['sequences']} "
                        f"sequences of {theirs['seconds']:g} s); pass --overwrite to replace it")
                return previous
        except (OSError, ValueError):
            pass
    if not overwrite:
        raise OutputExistsError(
            f"{out}: folder is not empty and is not a synthetic dataset written by danceanyway "
            "(pass --overwrite to write into it anyway; no file is deleted)")
    return previous


def write_synthetic_dataset(out: str | os.PathLike, *, sequences: int = 20, seconds: float = 20.0,
                            seed: int = 0, overwrite: bool = False, progress: bool = True) -> SynthSummary:
    """Generate ``sequences`` dances of ``seconds`` each on procedural songs, AIST++ layout.

    Parameters
    ----------
    out : str or PathLike
        Dataset root. Must be absent, empty, a previous synthetic dataset, or ``overwrite``.
    sequences : int
        Number of motion sequences, >= 3 (train, val and test each get at least one).
    seconds : float
        Length of every sequence and song, >= 2 s.
    seed : int
        Everything is a function of it: the same seed gives byte-identical files.
    overwrite : bool
        Write into a non-empty folder that is not a synthetic dataset (nothing is deleted).
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    SynthSummary
    """
    _check_arguments(sequences=sequences, seconds=seconds, seed=seed)
    out = Path(out)
    previous = _check_destination(out, overwrite=overwrite, settings={
        "seed": int(seed), "sequences": int(sequences), "seconds": float(seconds)})
    plan_rng = np.random.default_rng([seed, 0])
    seqs, music = _plan(sequences=int(sequences), rng=plan_rng)
    written: list[str] = []
    with tqdm(total=len(music) + len(seqs), desc="synth-data", unit="file", disable=not progress) as bar:
        songs = _write_songs(out, music, seconds=float(seconds), seed=seed, written=written, bar=bar)
        _write_motions(out, seqs, songs, n_frames=int(round(seconds * FPS)), seed=seed, written=written, bar=bar)
    names = [s["name"] for s in seqs]
    splits, ignore = _write_splits(out, names, plan_rng, written=written)
    # Files of a previous run that this run did not rewrite would be read as part of the
    # dataset; they were written by us (listed in its marker), so they may go.
    for rel in sorted(set(previous) - set(written)):
        stale = out / rel
        if stale.is_file() and rel.split("/")[0] in ("motions", "wav", "splits"):
            stale.unlink()
    info = {
        "format": MARKER_FORMAT, "version": MARKER_VERSION, "seed": int(seed), "sequences": int(sequences),
        "seconds": float(seconds), "fps": FPS,
        "music": {mid: {"bpm": songs[mid].bpm, "sample_rate": songs[mid].sample_rate,
                        "beat_times": [round(float(b), 6) for b in songs[mid].beat_times]} for mid in music},
        "genres": {s["name"]: s["genre"] for s in seqs},
        "files": written + [MARKER],
    }
    atomic_write_text(out / MARKER, json.dumps(info, indent=1, sort_keys=True) + "\n")
    return SynthSummary(root=out, sequences=names, music=music, splits=splits, ignore=ignore,
                        seconds=float(seconds))


#: The largest procedural dataset: 10 000 sequences of at most an hour (1e7 s would ask for TiB).
MAX_SEQUENCES, MAX_SECONDS = 10_000, 3600.0


def _check_arguments(*, sequences: Any, seconds: Any, seed: Any) -> None:
    if not isinstance(sequences, (int, np.integer)) or isinstance(sequences, bool) or sequences < 3:
        raise ConfigError(f"sequences must be an int >= 3 (one each for train, val and test), got {sequences!r}")
    if sequences > MAX_SEQUENCES:
        raise ConfigError(f"sequences must be at most {MAX_SEQUENCES}, got {sequences!r}")
    if not (isinstance(seconds, (int, float)) and np.isfinite(seconds) and 2.0 <= seconds <= MAX_SECONDS):
        raise ConfigError(f"seconds must be from 2 to {MAX_SECONDS:g} (an hour), got {seconds!r}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"seed must be a non-negative int, got {seed!r}")


def _write_songs(out: Path, music: list[str], *, seconds: float, seed: int, written: list[str],
                 bar: Any) -> dict[str, Any]:
    """One procedural song per music id, at a sample rate drawn from its own generator."""
    songs = {}
    for k, mid in enumerate(music):
        rng = np.random.default_rng([seed, 1, k])
        sr = SAMPLE_RATES[int(rng.integers(len(SAMPLE_RATES)))]
        songs[mid] = song = synthesize_song(bpm=aist_music_bpm(mid), seconds=seconds, sample_rate=sr, rng=rng)
        rel = f"wav/{mid}.wav"
        atomic_write_bytes(out / rel, _wav_bytes(song.waveform, song.sample_rate))
        written.append(rel)
        bar.update(1)
    return songs


def _write_motions(out: Path, seqs: list[dict[str, Any]], songs: dict[str, Any], *, n_frames: int,
                   seed: int, written: list[str], bar: Any) -> None:
    """One dance per sequence on its song's beats, as an AIST++ motion pickle.

    The pickle has AIST++'s own variation (a fitted scale of 90-100, a fitting loss), which the
    package's exporter does not write, so it is built here.
    """
    for k, seq in enumerate(seqs):
        rng = np.random.default_rng([seed, 2, k])
        dance = generate_dance(beat_times=songs[seq["music"]].beat_times, n_frames=n_frames,
                               genre=seq["genre"], rng=rng)
        scaling = np.array([rng.uniform(90.0, 100.0)], dtype=np.float32)
        # AIST++ stores the SMPL translation (pelvis = trans + J0), multiplied by the fitted scale.
        trans = (dance.pelvis - SMPL_J0) * float(scaling[0])
        data = {
            "smpl_poses": dance.poses.reshape(n_frames, 72).astype(np.float32),
            "smpl_trans": trans.astype(np.float32),
            "smpl_scaling": scaling,
            "smpl_loss": float(rng.uniform(0.5, 2.0)),
        }
        rel = f"motions/{seq['name']}.pkl"
        atomic_write_bytes(out / rel, pickle.dumps(data, protocol=_PICKLE_PROTOCOL))
        written.append(rel)
        bar.update(1)


def _write_splits(out: Path, names: list[str], plan_rng: np.random.Generator, *,
                  written: list[str]) -> tuple[dict[str, list[str]], list[str]]:
    splits = _splits(names, plan_rng)
    for split, members in splits.items():
        rel = f"splits/crossmodal_{split}.txt"
        atomic_write_text(out / rel, "".join(f"{m}\n" for m in members))
        written.append(rel)
    # Like the real ignore list, one training sequence is listed once there are enough to spare.
    ignore = [splits["train"][0]] if len(splits["train"]) >= 8 else []
    atomic_write_text(out / "ignore_list.txt", "".join(f"{m}\n" for m in ignore))
    written.append("ignore_list.txt")
    return splits, ignore
