"""AIST++ street dance (the MotionMind export) as a dataset: the split, the beats, the music.

Reading a clip (``.t2.json`` -> SMPL-24 joints) is the motion layer's:
:mod:`danceanyway.motion.formats.motionmind`. This module decides which clips train, validate
and test (stratified by genre, as Dance with Melody's: ``data.dwm.split_for_genre``) and gives
``prepare_cache`` what it asks of a dataset.

**No music comes with the clips** (the AIST music cannot be brought here). Each clip gets a
track synthesised by the package's procedural music (``data.synth_music``) at the tempo of its
AIST music piece (known from its name: pieces 0-5 at 80-130 BPM, house at 110-135) and at the
beat phase its motion dances: :func:`beat_phase` places a beat grid of that tempo where the
clip's kinematic beats (its joint-speed minima, as BAS counts them) fall closest. The model can
therefore learn the clips' movement, genre and relation to the beat, not the timbre of
street-dance music (docs/design/data.md, "AIST++ street dance (MotionMind)").
"""

from __future__ import annotations

import functools
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import soundfile as sf

from ..audio import librosa_beat, load_audio
from ..errors import DatasetError, MotionFormatError
from ..genres import parse_genre
from ..io import atomic_path
from ..metrics.beat import beat_alignment_score
from ..motion import Motion, motion_bones, read_motion
from ..motion.formats.motionmind import SUFFIX, clip_name
from ..skeleton import SMPL_FPS, bones_to_joints
from .aist import GENRES, SequenceName, parse_sequence_name
from .dwm import split_for_genre
from .registry import DatasetKind
from .synth_music import aist_music_bpm, synthesize_song

MUSIC_RATE = 22050
#: Seconds of music past a clip's end (the features' last window).
MUSIC_TAIL = 1.0
#: Phase steps tried per beat (1/60 s at 120 BPM).
PHASE_STEPS = 30


def parse_clip_name(name: str) -> SequenceName:
    """An AIST++ sequence name (``data.aist.parse_sequence_name``) of one of its ten genres,
    danced to a piece of its own genre; DatasetError naming it otherwise."""
    try:
        parts = parse_sequence_name(name)
    except DatasetError:
        parts = None
    if parts is None or parts.genre not in GENRES or parts.music_id[1:3] != parts.genre[1:]:
        raise DatasetError(f"{name}: not an AIST++ sequence name (g<GENRE>_s<SITUATION>_c<CAMERA>_d<DANCER>_m<GENRE><0-5>"
                           f"_ch<N>, genres {', '.join(GENRES)})")
    return parts


def clip_bpm(name: str) -> float:
    """The tempo of a clip's music piece (AIST Dance DB's table), from its name."""
    return aist_music_bpm(parse_clip_name(name).music_id)


def beat_phase(joints: np.ndarray, *, bpm: float, fps: float = SMPL_FPS) -> tuple[float, float]:
    """The first beat (seconds, in [0, 60/bpm)) whose grid a motion dances best, and that BAS.

    Every phase of :data:`PHASE_STEPS` per beat is scored by the beat-alignment score of the
    motion against the grid; the best is kept (ties: the earliest).
    """
    period = 60.0 / bpm
    seconds = len(joints) / fps
    best = (0.0, -1.0)
    for k in range(PHASE_STEPS):
        first = period * k / PHASE_STEPS
        beats = np.round((first + period * np.arange(int(seconds / period) + 1)) * fps).astype(np.int64)
        score = beat_alignment_score(joints, beats, fps=fps)
        if score > best[1]:
            best = (first, score)
    return best


@dataclass(frozen=True)
class Carrier:
    """A real song that street clips can dance to: its file, where its dance starts, its tempo
    and its beats (seconds from ``start``)."""

    path: Path
    start: float
    bpm: float
    beats: np.ndarray


def carrier_songs(songs: list[tuple[Path, float]]) -> list[Carrier]:
    """The songs (file, start) with their tempo and beats (librosa's tracker, from ``start``)."""
    out = []
    for path, start in songs:
        y = load_audio(path, sample_rate=MUSIC_RATE)[int(start * MUSIC_RATE):]
        tempo, frames = librosa_beat().beat_track(y=y, sr=MUSIC_RATE, units="time")
        beats = np.asarray(frames, dtype=np.float64)
        if len(beats) >= 8:
            out.append(Carrier(path=Path(path), start=float(start), bpm=60.0 / float(np.median(np.diff(beats))),
                               beats=beats))
    return out


def carried_track(carrier: Carrier, *, bpm: float, first: float, seconds: float) -> np.ndarray:
    """``seconds`` of ``carrier`` stretched to ``bpm``, its beats moved onto the grid whose first
    beat is ``first`` (the clip's): a real song in the street clip's tempo and phase."""
    import librosa

    rate = bpm / carrier.bpm
    need = int((seconds * rate + 2 * 60.0 / carrier.bpm) * MUSIC_RATE)
    y = load_audio(carrier.path, sample_rate=MUSIC_RATE)[int(carrier.start * MUSIC_RATE):][:need]
    y = librosa.effects.time_stretch(y, rate=rate)
    # The stretched song's own beats (the tracker prepare uses): the phase they share most, moved
    # onto `first` by dropping the start.
    _, beats = librosa_beat().beat_track(y=y, sr=MUSIC_RATE, units="time")
    period = 60.0 / bpm
    phases = np.mod(np.asarray(beats, dtype=np.float64), period)
    bins = np.histogram(phases, bins=PHASE_STEPS, range=(0.0, period))[0]
    peak = (np.argmax(bins) + 0.5) * period / PHASE_STEPS
    near = phases[np.abs((phases - peak + period / 2) % period - period / 2) < period / PHASE_STEPS]
    phase = float(np.median(near)) if len(near) else peak
    y = y[int(round(((phase - first) % period) * MUSIC_RATE)):]
    out = np.zeros(int(seconds * MUSIC_RATE), dtype=np.float32)
    out[: min(len(y), len(out))] = y[: len(out)]
    return out


class MotionMindDataset:
    """A folder of ``<AIST++ name>.t2.json`` clips; their music is written into ``music_dir``:
    synthesised, or with ``carriers`` a real song stretched to the clip's tempo and phase."""

    kind = "motionmind"
    ignore_list: list[str] = []
    #: The genre is not in the music (synthesised, or another genre's song): training always tells it.
    own_music = False

    def __init__(self, root: str | os.PathLike, music_dir: str | os.PathLike,
                 carriers: Callable[[], list[Carrier]] | None = None) -> None:
        self.root = Path(root)
        self.music_dir = Path(music_dir)
        self._carrier_songs = carriers  # asked for once, when a first track is written
        self._carriers: list[Carrier] | None = None
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: MotionMind folder not found")
        files = sorted(p for p in self.root.iterdir() if p.name.endswith(SUFFIX))
        if not files:
            raise DatasetError(f"{self.root}: no <AIST++ name>{SUFFIX} clips; is this the MotionMind folder?")
        self.names = [clip_name(p) for p in files]
        for name in self.names:
            try:
                parse_clip_name(name)
            except DatasetError as exc:
                raise DatasetError(f"{self.root / (name + SUFFIX)}: {exc}") from None
        self._splits: dict[str, list[str]] = {"train": [], "val": [], "test": []}
        for genre in GENRES:
            part = split_for_genre([n for n in self.names if parse_clip_name(n).genre == genre])
            for split, names in part.items():
                self._splits[split].extend(names)
        self._loaded: dict[str, Motion] = {}

    def load(self, seq: str) -> Motion:
        """The clip as read (the last one kept: ``prepare`` asks for its motion, then its music);
        a bad clip is one line naming its file."""
        if seq not in self._loaded:
            try:
                self._loaded = {seq: read_motion(self.seed_source(seq))}
            except MotionFormatError as exc:
                raise DatasetError(str(exc)) from None
        return self._loaded[seq]

    def sequences(self, split: str, *, drop_ignored: bool | None = None) -> list[str]:
        if split not in self._splits:
            raise DatasetError(f"split {split!r}: expected one of {list(self._splits)}")
        return list(self._splits[split])

    def genre(self, seq: str) -> str:
        return parse_genre(parse_clip_name(seq).genre)

    def music_id(self, seq: str) -> str:
        return seq  # each clip has its own phase, so its own track

    def seed_source(self, seq: str) -> Path:
        return self.root / f"{seq}{SUFFIX}"

    def music_start(self, seq: str) -> float:
        return 0.0

    def joints(self, seq: str) -> np.ndarray:
        """The clip's joints at 60 fps (the rate of the beat measures)."""
        bones, root = motion_bones(self.load(seq), fps=SMPL_FPS)
        return bones_to_joints(bones, root)

    def music_path(self, seq: str) -> Path:
        """The clip's track (written once, atomically) at its piece's tempo and its phase: the
        carrier song of the nearest tempo (several equally near: one by the clip's name), or
        without carriers the package's procedural music."""
        path = self.music_dir / f"{seq}.wav"
        if path.is_file():
            return path
        joints = self.joints(seq)
        bpm = clip_bpm(seq)
        first, _ = beat_phase(joints, bpm=bpm)
        seed = int(hashlib.sha256(seq.encode()).hexdigest()[:8], 16)  # one track per clip, always the same
        seconds = len(joints) / SMPL_FPS + MUSIC_TAIL
        if self._carriers is None:
            self._carriers = self._carrier_songs() if self._carrier_songs is not None else []
        if self._carriers:
            def gap(c: Carrier) -> float:  # tempo ratio, to one decimal of its log
                return round(abs(np.log(bpm / c.bpm)), 1)
            nearest = min(map(gap, self._carriers))
            near = sorted((c for c in self._carriers if gap(c) == nearest), key=lambda c: str(c.path))
            waveform = carried_track(near[seed % len(near)], bpm=bpm, first=first, seconds=seconds)
        else:
            waveform = synthesize_song(bpm=bpm, seconds=seconds, sample_rate=MUSIC_RATE,
                                       rng=np.random.default_rng(seed), first_beat=first).waveform
        self.music_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            sf.write(tmp, waveform, MUSIC_RATE, format="WAV", subtype="PCM_16")
        return path

    def motion(self, seq: str, *, fps: int) -> tuple[np.ndarray, np.ndarray, int]:
        """``(bones, root, motion_frames)`` at ``fps``; a bad clip is one line naming its file."""
        bones, root = motion_bones(self.load(seq), fps=fps)
        return bones, root, int(bones.shape[0])


#: The folder of a cache that holds the clips' music tracks.
MOTIONMIND_MUSIC = "motionmind_music"


def _open(values, opened, out_dir) -> MotionMindDataset:
    if out_dir is None:
        raise DatasetError(f"{values['motionmind']}: MotionMind clips are prepared into a cache only")
    # The clips' tracks are part of the cache (made once, deterministic). With Dance with Melody
    # in the same cache they are its training songs, stretched to each clip's tempo and phase:
    # every genre is then heard on real music (docs/design/genres.md). The songs are read only
    # when a clip's track is first written.
    dwm = opened.get("dwm")
    carriers = None if dwm is None else functools.partial(_training_songs, dwm)
    return MotionMindDataset(values["motionmind"], Path(out_dir) / MOTIONMIND_MUSIC, carriers=carriers)


def _training_songs(dwm) -> list[Carrier]:
    """Dance with Melody's training songs, from where their dances start, as street clips' carriers."""
    return carrier_songs([(dwm.music_path(s), dwm.music_start(s)) for s in dwm.sequences("train")])


DATASET = DatasetKind(
    name="motionmind", title="aist++ motionmind", open=_open,
    options={"motionmind": "folder of AIST++ street-dance clips as MotionMind exported them "
                           "(<AIST++ name>.t2.json); split stratified by genre; each clip's music is "
                           "synthesised at its piece's tempo and its motion's beat phase"})
