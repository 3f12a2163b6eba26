"""Procedural songs with exactly known beats: drums, bass and chords. numpy only.

Every song is four-on-the-floor: a kick on every beat, a snare on beats 2 and 4, hi-hats on the
eighths, with fills and extra hits that vary per song. The kick is the loudest, lowest-latency
element on purpose: beat trackers (``librosa.beat.beat_track``) lock onto it, so the beat times
a tracker reports on these songs agree with the beat times the synthesiser placed.

Shape legend: n audio samples, nb beats.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

SAMPLE_RATES = (22050, 44100)
TIMBRES = ("saw", "square", "fm", "pluck")
MIN_BPM, MAX_BPM = 60.0, 200.0

# Chord progressions as scale degrees (0-based) of a major or natural-minor scale.
_PROGRESSIONS = (
    (0, 4, 5, 3),  # I V vi IV
    (0, 5, 3, 4),  # I vi IV V
    (5, 3, 0, 4),  # vi IV I V
    (0, 3, 4, 3),  # I IV V IV
    (0, 0, 3, 4),
    (0, 6, 5, 6),  # minor: i VII VI VII
)
_MAJOR = (0, 2, 4, 5, 7, 9, 11)
_MINOR = (0, 2, 3, 5, 7, 8, 10)


@dataclass(frozen=True)
class Song:
    """A synthesised song and the ground truth of its rhythm.

    Attributes
    ----------
    waveform : np.ndarray [shape=(n,), float32]
        Mono audio in [-1, 1].
    sample_rate : int
    bpm : float
    beat_times : np.ndarray [shape=(nb,), float64]
        Seconds of every beat (kick) inside the song, sorted.
    downbeats : np.ndarray [shape=(nb,), bool]
        True for the first beat of each 4/4 bar.
    """

    waveform: np.ndarray
    sample_rate: int
    bpm: float
    beat_times: np.ndarray
    downbeats: np.ndarray

    @property
    def seconds(self) -> float:
        return len(self.waveform) / self.sample_rate


def _check(*, bpm: float, seconds: float, sample_rate: int) -> None:
    if not (np.isfinite(bpm) and MIN_BPM <= bpm <= MAX_BPM):
        raise ConfigError(f"synthesize_song: bpm must be in [{MIN_BPM:g}, {MAX_BPM:g}], got {bpm!r}")
    if not (np.isfinite(seconds) and seconds > 0):
        raise ConfigError(f"synthesize_song: seconds must be > 0, got {seconds!r}")
    if sample_rate not in SAMPLE_RATES:
        raise ConfigError(f"synthesize_song: sample_rate must be one of {SAMPLE_RATES}, got {sample_rate!r}")


def _add(out: np.ndarray, sound: np.ndarray, start: int, gain: float) -> None:
    """Mix ``sound`` into ``out`` at sample ``start``, cropped at the end of the song."""
    if start >= len(out) or start < 0:
        return
    n = min(len(sound), len(out) - start)
    out[start:start + n] += gain * sound[:n]


def _kick(sr: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.35 * sr)) / sr
    f_low = rng.uniform(42.0, 55.0)
    freq = f_low + rng.uniform(80.0, 120.0) * np.exp(-t / 0.03)
    body = np.sin(2 * np.pi * np.cumsum(freq) / sr) * np.exp(-t / rng.uniform(0.10, 0.16))
    # A short broadband click gives the onset detector a sharp attack to lock onto.
    click = rng.standard_normal(len(t)) * np.exp(-t / 0.002)
    return body + 0.5 * click


def _snare(sr: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.25 * sr)) / sr
    noise = np.diff(rng.standard_normal(len(t) + 1))  # first difference = crude high-pass
    tone = np.sin(2 * np.pi * rng.uniform(170.0, 220.0) * t) * np.exp(-t / 0.04)
    return 0.45 * noise * np.exp(-t / rng.uniform(0.05, 0.09)) + 0.6 * tone


def _hat(sr: int, rng: np.random.Generator, *, open_: bool = False) -> np.ndarray:
    t = np.arange(int((0.2 if open_ else 0.06) * sr)) / sr
    noise = np.diff(np.diff(rng.standard_normal(len(t) + 2)))
    return 0.25 * noise * np.exp(-t / (0.06 if open_ else 0.012))


def _tone(kind: str, freqs: np.ndarray, dur: float, sr: int, *, decay: float) -> np.ndarray:
    """One note or chord (sum over ``freqs``) of timbre ``kind``, ``dur`` seconds long."""
    t = np.arange(max(1, int(dur * sr))) / sr
    env = np.minimum(1.0, t / 0.005) * np.exp(-t / decay)
    release = np.minimum(1.0, (dur - t) / 0.01).clip(0.0, 1.0)  # no click at note end
    out = np.zeros_like(t)
    for f in np.atleast_1d(freqs):
        phase = f * t
        if kind == "saw":
            wave = 2.0 * (phase - np.floor(phase + 0.5))
        elif kind == "square":
            wave = np.sign(np.sin(2 * np.pi * phase)) * 0.7
        elif kind == "fm":
            index = 2.5 * np.exp(-t / 0.15)
            wave = np.sin(2 * np.pi * phase + index * np.sin(2 * np.pi * 2.0 * phase))
        elif kind == "pluck":
            wave = sum(np.sin(2 * np.pi * h * phase) * np.exp(-t * (2.0 + 3.0 * h)) / h for h in range(1, 7))
        else:  # pragma: no cover - kinds come from TIMBRES
            raise ConfigError(f"unknown timbre {kind!r}; expected one of {TIMBRES}")
        out += wave
    return out * env * release / max(1, len(np.atleast_1d(freqs)))


def _midi_hz(note: np.ndarray | float) -> np.ndarray:
    return 440.0 * 2.0 ** ((np.asarray(note, dtype=np.float64) - 69.0) / 12.0)


def synthesize_song(*, bpm: float, seconds: float, sample_rate: int = 22050,
                    rng: np.random.Generator, first_beat: float | None = None) -> Song:
    """Synthesise a 4/4 song of ``seconds`` at ``bpm`` with known beat times.

    Parameters
    ----------
    bpm : float
        Tempo, in [60, 200].
    seconds : float
        Length of the song, > 0.
    sample_rate : int
        22050 or 44100.
    rng : np.random.Generator
        Source of every random choice: the same generator state gives the same samples.
    first_beat : float, optional
        Seconds of the first kick, in [0, 60 / bpm) (a dance's beat phase); default: a random
        0.05-0.35 s, like real recordings.

    Returns
    -------
    Song
        ``waveform (n,)`` float32 with ``n = round(seconds * sample_rate)`` and the beat times.
    """
    _check(bpm=bpm, seconds=seconds, sample_rate=sample_rate)
    sr = sample_rate
    n = int(round(seconds * sr))
    beat = 60.0 / bpm
    offset = rng.uniform(0.05, 0.35)  # first kick a little after the start, like real recordings
    if first_beat is not None:
        if not (isinstance(first_beat, (int, float)) and 0 <= first_beat < beat):
            raise ConfigError(f"first_beat={first_beat!r}: expected seconds in [0, {beat:g})")
        offset = float(first_beat)
    beat_times = offset + beat * np.arange(int(np.floor((seconds - offset) / beat)) + 1)
    beat_times = beat_times[beat_times < seconds]
    downbeats = (np.arange(len(beat_times)) % 4) == 0

    levels = {
        "kick": rng.uniform(0.9, 1.0), "snare": rng.uniform(0.35, 0.55), "hat": rng.uniform(0.08, 0.18),
        "bass": rng.uniform(0.25, 0.4), "chords": rng.uniform(0.12, 0.25),
    }
    drums = _drums(beat_times, beat=beat, n=n, sr=sr, levels=levels, rng=rng)
    n_bars = int(np.ceil(len(beat_times) / 4)) + 1
    music = _harmony(offset=offset, beat=beat, n_bars=n_bars, n=n, sr=sr, levels=levels, rng=rng)
    y = drums + music
    peak = float(np.max(np.abs(y))) if n else 0.0
    y = y * (0.89 / peak) if peak > 0 else y
    return Song(waveform=y.astype(np.float32), sample_rate=sr, bpm=float(bpm),
                beat_times=beat_times.astype(np.float64), downbeats=downbeats)

def _drums(beat_times: np.ndarray, *, beat: float, n: int, sr: int, levels: dict[str, float],
           rng: np.random.Generator) -> np.ndarray:
    """Kick on every beat, snare on 2 and 4, off-beat hats, a fill every 4 or 8 bars."""
    kick, snare, hat, open_hat = _kick(sr, rng), _snare(sr, rng), _hat(sr, rng), _hat(sr, rng, open_=True)
    drums = np.zeros(n)
    fill_every = int(rng.choice([4, 8]))  # bars between fills
    syncopated_kick = rng.random() < 0.5
    open_hats = rng.random() < 0.4
    for b, t in enumerate(beat_times):
        at = int(round(t * sr))
        bar, pos = divmod(b, 4)
        _add(drums, kick, at, levels["kick"])
        if pos in (1, 3):
            _add(drums, snare, at, levels["snare"])
        off = int(round((t + beat / 2) * sr))
        _add(drums, open_hat if open_hats and pos == 3 else hat, off, levels["hat"])
        _add(drums, hat, at, 0.6 * levels["hat"])
        if syncopated_kick and pos == 2 and bar % 2 == 1:
            _add(drums, kick, int(round((t + beat * 0.75) * sr)), 0.35 * levels["kick"])
        if pos == 3 and (bar + 1) % fill_every == 0:
            # Fill: sixteenth-note snares over the last beat of the phrase, crescendo.
            for k in (1, 2, 3):
                _add(drums, snare, int(round((t + beat * k / 4) * sr)), levels["snare"] * (0.3 + 0.15 * k))
    return drums


def _harmony(*, offset: float, beat: float, n_bars: int, n: int, sr: int, levels: dict[str, float],
             rng: np.random.Generator) -> np.ndarray:
    """Bass and chord stabs: a progression, one chord per bar, in a random key and mode."""
    prog = _PROGRESSIONS[int(rng.integers(len(_PROGRESSIONS)))]
    scale = _MINOR if prog[1] == 6 or rng.random() < 0.4 else _MAJOR
    root = int(rng.integers(40, 48))  # E2..B2 for the bass
    bass_kind, chord_kind = (str(k) for k in rng.choice(TIMBRES, size=2))
    bass_eighths = rng.random() < 0.5
    music = np.zeros(n)
    bar_len = 4 * beat
    for bar in range(n_bars):
        degree = prog[bar % len(prog)]
        bar_start = offset + bar * bar_len
        bass_note = root + scale[degree]
        steps = 8 if bass_eighths else 4
        for s in range(steps):
            dur = bar_len / steps
            note = bass_note + (12 if bass_eighths and s % 2 == 1 else 0)
            _add(music, _tone(bass_kind, _midi_hz(note), dur * 0.9, sr, decay=0.25),
                 int(round((bar_start + s * dur) * sr)), levels["bass"])
        triad = [root + 12 + scale[(degree + k) % 7] + 12 * ((degree + k) // 7) for k in (0, 2, 4)]
        stabs = (0.0, 1.5, 2.5) if chord_kind in ("pluck", "fm") else (0.0, 2.0)
        for s in stabs:
            _add(music, _tone(chord_kind, _midi_hz(np.array(triad, dtype=np.float64)), beat * 1.4, sr, decay=0.4),
                 int(round((bar_start + s * beat) * sr)), levels["chords"])
    return music


def aist_music_bpm(music_id: str) -> float:
    """Tempo of an AIST++ music id (``mBR0`` ... ``mWA5``): mHO -> 110 + 5d, others 80 + 10d.

    Raises
    ------
    ConfigError
        If ``music_id`` is not ``m`` + two letters + one digit 0-5.
    """
    if not (len(music_id) == 4 and music_id[0] == "m" and music_id[1:3].isalpha()
            and music_id[3].isdigit() and int(music_id[3]) <= 5):
        raise ConfigError(f"music id {music_id!r}: expected 'm' + genre letters + digit 0-5, e.g. 'mBR0'")
    d = int(music_id[3])
    return 110.0 + 5.0 * d if music_id[1:3] == "HO" else 80.0 + 10.0 * d
