"""Audio in, motion-rate features out: MFCC (+Δ, ΔΔ), Chroma CENS, onset strength and beats.

Shape legend: n samples, T frames at the model rate (``AudioConfig.fps``), c channels,
B beat slots (``ClipConfig.max_beats``).

Time has one source of truth: audio is loaded at ``sample_rate = fps * hop_length``
(10 x 1536 = 15360 Hz), so the centred analysis frame i of every feature sits at
``i * hop_length / sample_rate = i / fps`` seconds, exactly motion frame i. A signal of n samples
has ``T = n // hop_length`` frames; librosa returns ``1 + n // hop_length`` centred frames and the
extra one is cropped, so every feature array has exactly T rows.

Beats are tracked on a finer hop (``AudioConfig.beat_hop_length``) for timing precision and then
rounded to the nearest motion frame.
"""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import soundfile as sf

from .config import AudioConfig, ClipConfig
from .errors import AudioError

__all__ = [
    "SILENCE_PEAK",
    "AudioFeatures",
    "load_audio",
    "extract_features",
    "load_features",
    "song_span",
    "clip_beats",
    "sample_at_frames",
    "grid_beats",
]

# Peak amplitude above which a file is refused: float files may exceed full scale (1.0) a little
# (intersample overs, unnormalised mixes), never by a factor of 1000 (+60 dB).
MAX_PEAK = 1e3
# Peak amplitude (full scale = 1.0) below which a signal counts as silence: -80 dBFS, the floor of
# 16-bit dither. Beat tracking on such a signal only finds noise, so it reports no beats.
SILENCE_PEAK = 1e-4

# librosa frames a signal of n samples into 1 + n // hop centred frames; one extra frame is
# expected and cropped. A larger disagreement means the framing convention changed: fail loudly.
_MAX_FRAME_SLACK = 2

# librosa warns about these on short or silent input; both are expected here and harmless
# (short input: the STFT zero-pads; silence: tuning estimation falls back to 0).
_QUIET_WARNINGS = (
    r"n_fft=\d+ is too large for input signal",
    r"Trying to estimate tuning from empty frequency set",
)


@dataclass(frozen=True)
class AudioFeatures:
    """Audio features aligned to the motion frame rate.

    Attributes
    ----------
    mfcc : np.ndarray [shape=(T, 3 * n_mfcc), dtype=float32]
        MFCC, their first and second time derivatives, concatenated in that order.
    chroma : np.ndarray [shape=(T, n_chroma), dtype=float32]
        Chroma CENS (0 on silent frames, never NaN).
    onset : np.ndarray [shape=(T,), dtype=float32]
        Onset strength (spectral flux) at the model rate.
    beats : np.ndarray [shape=(nb,), dtype=int64]
        Beat frames at ``fps``, sorted, unique, in ``[0, T)``. Empty for silence.
    tempo : float
        Estimated tempo in BPM; 0.0 when no beats were found.
    fps : int
        Frame rate of every array above.
    n_frames : int
        T.
    """

    mfcc: np.ndarray
    chroma: np.ndarray
    onset: np.ndarray
    beats: np.ndarray
    tempo: float
    fps: int
    n_frames: int

    def __post_init__(self) -> None:
        for name in ("mfcc", "chroma", "onset"):
            rows = getattr(self, name).shape[0]
            if rows != self.n_frames:
                raise AudioError(
                    f"AudioFeatures.{name} has {rows} frames, expected n_frames = {self.n_frames}"
                )
        if self.beats.size and (self.beats.min() < 0 or self.beats.max() >= self.n_frames):
            raise AudioError(
                f"AudioFeatures.beats must lie in [0, {self.n_frames}), got "
                f"[{self.beats.min()}, {self.beats.max()}]"
            )

    @property
    def duration(self) -> float:
        """Length in seconds covered by the frames (``n_frames / fps``)."""
        return self.n_frames / self.fps


# --------------------------------------------------------------------------------------------
# Loading


#: The lowest sample rate read as music: below it no beat can be heard (issue 20: a 1 Hz wav of
#: 12 samples was danced with 15 "beats").
MIN_SAMPLE_RATE = 4000


def load_audio(path: str | os.PathLike, *, sample_rate: int) -> np.ndarray:
    """Load an audio file as mono float32 at ``sample_rate``.

    wav, flac, ogg and mp3 are read with soundfile (libsndfile >= 1.1 decodes mp3); anything it
    cannot read (m4a/aac, opus in some containers, an older libsndfile's mp3) is decoded by the
    ffmpeg binary bundled with ``imageio-ffmpeg``. Multichannel audio is averaged to mono, then
    resampled with soxr (librosa's default high-quality resampler).

    Parameters
    ----------
    path : str or os.PathLike
        The audio file.
    sample_rate : int > 0
        Target sample rate in Hz (``AudioConfig.sample_rate`` for features).

    Returns
    -------
    y : np.ndarray [shape=(n,), dtype=float32]

    Raises
    ------
    AudioError
        If the file is missing, is not decodable audio, holds no samples, or holds NaN/inf.
    """
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, (int, np.integer)) or sample_rate <= 0:
        raise AudioError(f"load_audio: sample_rate must be a positive int, got {sample_rate!r}")
    sample_rate = int(sample_rate)
    path = Path(path)
    data, file_rate = _read_soundfile_or_ffmpeg(path, sample_rate=sample_rate)
    if data.shape[0] == 0:
        raise AudioError(f"{path}: audio file contains no samples")
    if file_rate < MIN_SAMPLE_RATE:
        raise AudioError(f"{path}: sampled at {file_rate} Hz; music needs at least {MIN_SAMPLE_RATE} Hz "
                         f"(telephone audio is 8000 Hz), so there is no rhythm to dance to")
    # Check before resampling: the resampler would smear one NaN over its whole filter length.
    if not np.isfinite(data).all():
        bad = int(np.count_nonzero(~np.isfinite(data)))
        raise AudioError(f"{path}: audio contains {bad} non-finite (NaN/inf) samples")

    peak = float(np.abs(data).max())
    if peak > MAX_PEAK:
        raise AudioError(f"{path}: samples reach {peak:.3g}, far beyond full scale (1.0): not audio a player "
                         f"would play (a float file written without scaling?)")
    # Mono without a float64 copy of the song (a 2-hour file is 0.6 GB as float32 already).
    y = data[:, 0] if data.shape[1] == 1 else data.mean(axis=1, dtype=np.float32)
    del data
    if file_rate != sample_rate:
        y = _resample(y, file_rate, sample_rate)
    if y.shape[0] == 0:
        raise AudioError(f"{path}: audio file contains no samples at {sample_rate} Hz")
    return y


@contextlib.contextmanager
def quiet_c_stderr() -> Iterator[None]:
    """Silence what C libraries print straight to file descriptor 2 for the block.

    libsndfile's mp3 decoder (mpg123) writes notes such as "Warning: Xing stream size off by more
    than 1%" to fd 2 on many real files; they are not errors (a real error raises), and a user
    should see only the package's own lines. Python's ``sys.stderr`` is left alone.
    """
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (a detached process): nothing to silence
        yield
        return
    sys.stderr.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(devnull)
        os.close(saved)


def _resample(y: np.ndarray, file_rate: int, sample_rate: int) -> np.ndarray:
    """``librosa.resample(res_type="soxr_hq")``'s samples, by soxr itself: librosa's wrapper
    holds two more copies of the song (0.6 GB more for an hour)."""
    import soxr  # librosa's resampler; installed with it

    out = soxr.resample(np.ascontiguousarray(y, dtype=np.float32), file_rate, sample_rate, quality="soxr_hq")
    n = int(np.ceil(y.shape[0] * float(sample_rate) / file_rate))  # librosa's length
    if out.shape[0] < n:
        out = np.concatenate([out, np.zeros(n - out.shape[0], dtype=np.float32)])
    return np.ascontiguousarray(out[:n], dtype=np.float32)


def _read_soundfile_or_ffmpeg(path: Path, *, sample_rate: int) -> tuple[np.ndarray, int]:
    """Return ``(data (n, channels) float32, rate)``, trying soundfile first, then ffmpeg."""
    try:
        with quiet_c_stderr():
            data, rate = sf.read(str(path), dtype="float32", always_2d=True)
        return data, int(rate)
    except (sf.SoundFileError, RuntimeError) as exc:
        # The read is the check: a missing path or a folder is told apart only once it failed
        # (the caller's door, e.g. `generate`, checked it already).
        if not path.exists():
            raise AudioError(f"{path}: audio file not found") from None
        if not path.is_file():
            raise AudioError(f"{path}: not a file, expected an audio file") from None
        # soundfile prefixes "Error opening '<path>': "; the path already leads our message.
        soundfile_reason = _one_line(str(exc)).split("': ", 1)[-1]
        if soundfile_reason.startswith("File does not exist"):  # libsndfile's words for "not a format I read"
            soundfile_reason = "not a format it reads"
    data = _decode_with_ffmpeg(path, sample_rate=sample_rate, soundfile_reason=soundfile_reason)
    return data, sample_rate


def _decode_with_ffmpeg(path: Path, *, sample_rate: int, soundfile_reason: str) -> np.ndarray:
    """Decode any ffmpeg-readable file to ``(n, 2)`` float32 at ``sample_rate``.

    Two output channels make the downmix ours, not ffmpeg's: ffmpeg duplicates a mono input into
    both channels and keeps stereo as is, so the later channel mean is the plain L/R average in
    both cases (ffmpeg's own stereo-to-mono matrix is not guaranteed to be a plain mean).
    """
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as exc:
        raise AudioError(
            f"{path}: not readable by soundfile ({soundfile_reason}) and no ffmpeg fallback "
            f"is available ({_one_line(str(exc))})"
        ) from None
    cmd = [
        exe, "-nostdin", "-hide_banner", "-loglevel", "error", "-i", str(path), "-vn",
        "-f", "f32le", "-acodec", "pcm_f32le", "-ac", "2", "-ar", str(sample_rate), "-",
    ]
    proc = subprocess.run(cmd, capture_output=True, check=False)
    if proc.returncode != 0:
        reason = proc.stderr.decode("utf-8", "replace").strip().splitlines()
        if any("does not contain any stream" in line for line in reason):
            # ffmpeg's last line ("Error opening output files") would not say what is wrong.
            raise AudioError(f"{path}: the file has no audio stream (a video without sound?); nothing to dance to")
        raise AudioError(
            f"{path}: not a readable audio file (soundfile: {soundfile_reason}; "
            f"ffmpeg: {_one_line(reason[0] if reason else 'exit code ' + str(proc.returncode))})"
        )
    n = len(proc.stdout) // 8  # 2 channels x 4 bytes
    return np.frombuffer(proc.stdout[: n * 8], dtype="<f4").reshape(n, 2).astype(np.float32)


def _one_line(text: str) -> str:
    return " ".join(text.split())


# --------------------------------------------------------------------------------------------
# Features


def extract_features(y: np.ndarray, *, config: AudioConfig) -> AudioFeatures:
    """Compute motion-rate audio features of a mono signal sampled at ``config.sample_rate``.

    Parameters
    ----------
    y : np.ndarray [shape=(n,)], real, finite, n >= config.hop_length
        Mono audio at ``config.sample_rate`` (as returned by :func:`load_audio`).
    config : AudioConfig
        Frame rate, hop lengths and feature sizes.

    Returns
    -------
    AudioFeatures
        With ``T = n // config.hop_length`` frames: ``mfcc (T, 3 * n_mfcc)``,
        ``chroma (T, n_chroma)``, ``onset (T,)``, ``beats (nb,)``, ``tempo``.

    Raises
    ------
    AudioError
        If ``y`` is not a 1-D finite real array of at least one hop, or a librosa feature does
        not have the expected number of frames.
    """
    import librosa  # heavy (numba); only where audio is analysed

    y = _check_signal(y, config=config)
    n_frames = y.shape[0] // config.hop_length

    with warnings.catch_warnings():
        for message in _QUIET_WARNINGS:
            warnings.filterwarnings("ignore", message=message, category=UserWarning)
        # The chroma (the CQT) is made beside the rest, on a second thread: librosa's FFTs and
        # numpy release the GIL, so on two cores the features take the time of the longer part.
        with ThreadPoolExecutor(max_workers=1) as beside:
            chroma = beside.submit(_chroma, librosa, y, config=config)
            mfcc_all, onset = _mfcc_and_onset(librosa, y, config=config)
            beats, tempo = _track_beats(y, config=config, n_frames=n_frames)
            chroma = chroma.result()

    return AudioFeatures(
        mfcc=_fit_frames(mfcc_all, n_frames, name="mfcc").T.astype(np.float32),
        chroma=_fit_frames(chroma, n_frames, name="chroma").T.astype(np.float32),
        onset=_fit_frames(onset[None], n_frames, name="onset")[0].astype(np.float32),
        beats=beats,
        tempo=tempo,
        fps=config.fps,
        n_frames=n_frames,
    )


def _mfcc_and_onset(librosa: Any, y: np.ndarray, *, config: AudioConfig) -> tuple[np.ndarray, np.ndarray]:
    """MFCCs with their deltas (3 * n_mfcc, t) and the onset envelope (t,), librosa's layout."""
    sr, hop = config.sample_rate, config.hop_length
    # Frame-local features in chunks of CHUNK_FRAMES (with MARGIN_FRAMES of context each
    # side), so memory stays that of one chunk for a song of any length (issue 20: a 2-hour
    # song needed 7.5 GB); a song of one chunk is computed in one piece, as before.
    # The onset envelope comes from the same mel spectrogram (librosa's onset_strength
    # computes it again, with its own top_db clamp over the part: applied here alike).
    mel_onset = _by_chunks(y, hop, lambda part: _mel_and_onset(librosa, part, sr=sr, hop=hop))
    mel_db, onset = mel_onset[:-1], mel_onset[-1]
    # mfcc's own top_db clamp, over the whole song (librosa's default: 80 dB below the peak).
    mel_db = np.maximum(mel_db, mel_db.max() - MFCC_TOP_DB)
    mfcc = librosa.feature.mfcc(S=mel_db, sr=sr, n_mfcc=config.n_mfcc)
    # Derivatives along TIME (axis=-1 of librosa's (c, t) layout); the authors' code took
    # them along the coefficient axis. 'nearest' works for any length (interp needs
    # t >= delta_width) and keeps edge behaviour the same for short and long inputs.
    d1 = librosa.feature.delta(mfcc, width=config.delta_width, order=1, axis=-1, mode="nearest")
    d2 = librosa.feature.delta(mfcc, width=config.delta_width, order=2, axis=-1, mode="nearest")
    return np.concatenate([mfcc, d1, d2], axis=0), onset


def _chroma(librosa: Any, y: np.ndarray, *, config: AudioConfig) -> np.ndarray:
    """Chroma CENS (n_chroma, t), librosa's layout."""
    sr, hop = config.sample_rate, config.hop_length
    # The CQT's tuning is estimated over the whole signal when it is one chunk (librosa's
    # default); over chunks, as the median of theirs, so every chunk uses the same.
    starts = _chunk_starts(y, hop)
    tuning = None if starts is None else float(np.nanmedian(
        [librosa.estimate_tuning(y=y[i: i + CHUNK_FRAMES * hop], sr=sr, bins_per_octave=CENS_BINS_PER_OCTAVE)
         for i in starts if y.shape[0] - i >= sr] or [0.0]))  # a chunk of at least 1 s
    chroma = _by_chunks(y, hop, lambda part: librosa.feature.chroma_cens(
        y=part, sr=sr, hop_length=hop, n_chroma=config.n_chroma, tuning=tuning,
        bins_per_octave=CENS_BINS_PER_OCTAVE))
    # CENS normalises each frame; an all-zero frame can come out 0/0.
    return np.nan_to_num(chroma, nan=0.0, posinf=0.0, neginf=0.0)


def _mel_and_onset(librosa: Any, part: np.ndarray, *, sr: int, hop: int) -> np.ndarray:
    """The mel spectrogram in dB (no clamp) of ``part`` with its onset envelope as one more row:
    the envelope ``librosa.onset.onset_strength(y=part, ...)`` gives, from the same spectrogram."""
    mel_db = librosa.power_to_db(librosa.feature.melspectrogram(y=part, sr=sr, hop_length=hop), top_db=None)
    onset = librosa.onset.onset_strength(S=np.maximum(mel_db, mel_db.max() - ONSET_TOP_DB), sr=sr, hop_length=hop)
    return np.concatenate([mel_db, _fit_frames(onset[None], mel_db.shape[-1], name="onset")], axis=0)


def _check_signal(y: Any, *, config: AudioConfig) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 1:
        raise AudioError(f"audio signal y must be 1-D mono (n,), got shape {y.shape}")
    if not (np.issubdtype(y.dtype, np.floating) or np.issubdtype(y.dtype, np.integer)):
        raise AudioError(f"audio signal y must be real-valued, got dtype {y.dtype}")
    y = y.astype(np.float32, copy=False)
    if y.shape[0] < config.hop_length:
        raise AudioError(
            f"audio signal is too short: {y.shape[0]} samples, fewer than one hop "
            f"({config.hop_length} samples = {1 / config.fps:g} s at {config.sample_rate} Hz)"
        )
    if not np.isfinite(y).all():
        bad = int(np.count_nonzero(~np.isfinite(y)))
        raise AudioError(f"audio signal y contains {bad} non-finite (NaN/inf) samples")
    return y


#: Frames of one chunk of the frame-local features (5 minutes at 10 fps), and of the context
#: computed on each side of it and dropped (10 s: more than CENS smoothing's 41 frames and the
#: longest CQT filter).
CHUNK_FRAMES = 3000
MARGIN_FRAMES = 100
MFCC_TOP_DB = 80.0
ONSET_TOP_DB = 80.0  # librosa's power_to_db default, which onset_strength applies


CENS_BINS_PER_OCTAVE = 36  # librosa's default for chroma_cens


#: The tempogram's window (librosa's ``ac_size``) and its chunks, in onset-envelope frames.
TEMPO_WINDOW_S = 8.0
TEMPO_CHUNK_FRAMES = 20000


def _chunk_starts(y: np.ndarray, hop: int, *, chunk: int | None = None, margin: int | None = None) -> list[int] | None:
    """The first sample of every chunk, or None when the signal is one chunk."""
    chunk, margin = chunk or CHUNK_FRAMES, MARGIN_FRAMES if margin is None else margin
    total = y.shape[0] // hop + 1
    if total <= chunk + 2 * margin:
        return None
    return [f0 * hop for f0 in range(0, total, chunk)]


def _by_chunks(y: np.ndarray, hop: int, feature: Any, *, chunk: int | None = None,
               margin: int | None = None) -> np.ndarray:
    """``feature(y)`` (a (c, t) array of centred frames ``hop`` apart), computed chunk by chunk.

    Frame k of a part that starts at sample ``a * hop`` is frame ``a + k`` of the whole, so each
    chunk's frames are taken from a part that has ``margin`` frames (default ``MARGIN_FRAMES``)
    of context each side; ``chunk`` frames (default ``CHUNK_FRAMES``) at a time.
    """
    chunk, margin = chunk or CHUNK_FRAMES, MARGIN_FRAMES if margin is None else margin
    total = y.shape[0] // hop + 1  # librosa's centred frame count
    if _chunk_starts(y, hop, chunk=chunk, margin=margin) is None:
        return feature(y)
    pieces = []
    for f0 in range(0, total, chunk):
        f1 = min(total, f0 + chunk)
        a, b = max(0, f0 - margin), min(total, f1 + margin)
        part = feature(y[a * hop: b * hop])
        pieces.append(part[:, f0 - a: f0 - a + (f1 - f0)])
    return np.concatenate(pieces, axis=1)


def _fit_frames(x: np.ndarray, n_frames: int, *, name: str) -> np.ndarray:
    """Crop/edge-pad ``x (c, t)`` to ``(c, n_frames)``; raise if ``t`` is off by more than slack."""
    t = x.shape[-1]
    if abs(t - n_frames) > _MAX_FRAME_SLACK:
        raise AudioError(
            f"audio feature {name} has {t} frames but the signal has {n_frames} frames "
            f"(n // hop_length); expected at most {_MAX_FRAME_SLACK} frames difference"
        )
    if t >= n_frames:
        return x[..., :n_frames]
    return np.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, n_frames - t)], mode="edge")


def librosa_beat() -> Any:
    """``librosa.beat``, with its one numba function that librosa does not cache compiled once
    and cached like the others (librosa 0.11 declares ``__beat_local_score`` with
    ``cache=False``: ~2 s of compilation at every start of a process that tracks beats).

    The decorator sees ``cache=True`` only while ``librosa.beat`` is first imported; the code
    numba compiles, and so every beat, is the same. Every caller in the package takes it from
    here."""
    import sys

    if "librosa.beat" in sys.modules:
        return sys.modules["librosa.beat"]
    import numba

    original = numba.guvectorize

    def cached(*args: Any, **kwargs: Any) -> Any:
        return original(*args, **{**kwargs, "cache": True})

    numba.guvectorize = cached
    try:
        import librosa.beat
    finally:
        numba.guvectorize = original
    return librosa.beat


def _track_beats(y: np.ndarray, *, config: AudioConfig, n_frames: int) -> tuple[np.ndarray, float]:
    """Beat frames at ``config.fps`` (int64, sorted, unique, < n_frames) and tempo in BPM."""
    import librosa  # heavy (numba); only where audio is analysed

    if float(np.max(np.abs(y))) < SILENCE_PEAK:
        return np.zeros(0, dtype=np.int64), 0.0
    sr, hop = config.sample_rate, config.beat_hop_length
    envelope = _by_chunks(y, hop, lambda part: librosa.onset.onset_strength(y=part, sr=sr, hop_length=hop)[None])[0]
    if not np.any(envelope > 0):
        return np.zeros(0, dtype=np.int64), 0.0
    # librosa's tempo (the mean of the tempogram over time), with the tempogram made chunk by
    # chunk: whole, it is 384 lags x every envelope frame (1.3 GB for an hour).
    win = int(librosa.time_to_frames(TEMPO_WINDOW_S, sr=sr, hop_length=hop))
    tempogram = _by_chunks(envelope, 1, lambda part: librosa.feature.tempogram(
        onset_envelope=part, sr=sr, hop_length=hop, win_length=win), chunk=TEMPO_CHUNK_FRAMES, margin=win)
    tempo = float(librosa.feature.tempo(tg=tempogram.mean(axis=1, keepdims=True), sr=sr, hop_length=hop,
                                        aggregate=None)[0])
    _, times = librosa_beat().beat_track(
        onset_envelope=envelope, sr=sr, hop_length=hop, bpm=tempo, units="time"
    )
    # Round half up (not numpy's half-to-even) so a beat exactly between frames always moves later.
    frames = np.unique(np.floor(np.asarray(times, dtype=np.float64) * config.fps + 0.5).astype(np.int64))
    frames = frames[(frames >= 0) & (frames < n_frames)]
    return frames, (tempo if frames.size else 0.0)


def load_features(
    path: str | os.PathLike,
    *,
    config: AudioConfig,
    start: float | None = None,
    end: float | None = None,
) -> AudioFeatures:
    """Load an audio file and compute its features, optionally for the span ``[start, end)``.

    Parameters
    ----------
    path : str or os.PathLike
        Any file :func:`load_audio` reads.
    config : AudioConfig
    start, end : float or None
        Span in seconds, ``0 <= start < end <= duration``; None means the file's start / end.
        The audio is cut before feature extraction, so frame 0 of the result is at ``start``.

    Returns
    -------
    AudioFeatures
        With ``T = len(segment) // hop_length`` frames.

    Raises
    ------
    AudioError
        For every :func:`load_audio` error, an invalid span, or a span shorter than one hop.
    """
    sr = config.sample_rate
    y = load_audio(path, sample_rate=sr)
    t0 = None if start is None else _seconds(start, name="start", path=path)
    t1 = None if end is None else _seconds(end, name="end", path=path)
    i0, i1 = song_span(y.shape[0], sr, start=t0, end=t1, path=path)
    t0, t1 = (0.0 if t0 is None else t0), (y.shape[0] / sr if t1 is None else t1)
    segment = y[i0:i1]
    if segment.shape[0] < config.hop_length:
        raise AudioError(
            f"{path}: audio span [{t0:g}, {t1:g}) s is too short: {segment.shape[0]} samples, "
            f"fewer than one hop ({config.hop_length} samples = {1 / config.fps:g} s)"
        )
    return extract_features(segment, config=config)


def song_span(n_samples: int, sample_rate: int, *, start: float | None, end: float | None,
              path: str | os.PathLike) -> tuple[int, int]:
    """Samples ``[i0, i1)`` of the part ``[start, end)`` seconds of a song of ``n_samples``.

    None is the song's start / end. ``end`` may pass the last sample by half a sample (a
    duration printed and typed back); the one home of this rule, for :func:`load_features` and
    :func:`danceanyway.generate` alike.

    Raises
    ------
    AudioError
        Naming the file, unless ``0 <= start < end <= duration``.
    """
    duration = n_samples / sample_rate
    lo = 0.0 if start is None else float(start)
    hi = duration if end is None else float(end)
    if not (0.0 <= lo < hi <= duration + 0.5 / sample_rate):
        raise AudioError(
            f"{path}: start={lo:g} s, end={hi:g} s do not select a part of the song; "
            f"expected 0 <= start < end <= {duration:.3f} s (the song's duration)"
        )
    return int(round(lo * sample_rate)), min(n_samples, int(round(hi * sample_rate)))


def _seconds(value: Any, *, name: str, path: str | os.PathLike) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise AudioError(f"{path}: {name} must be a number of seconds, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise AudioError(f"{path}: {name} must be finite, got {value!r}")
    return value


# --------------------------------------------------------------------------------------------
# Beats


def clip_beats(beats: np.ndarray, *, start: int, clip: ClipConfig) -> dict[str, np.ndarray]:
    """Beat slots of the window ``[start, start + clip.clip_frames)``, relative to ``start``.

    Slots ``0 .. seed_beats-1`` hold the *last* ``seed_beats`` beats inside the seed
    ``[0, seed_frames)`` (fewer: the trailing seed slots are masked). Slots
    ``seed_beats .. max_beats-1`` hold the following beats in ``[seed_frames, clip_frames)`` in
    time order (more than fit: the latest are dropped; fewer: masked). Masked slots have
    frame 0, which is always a valid index into the window.

    Parameters
    ----------
    beats : np.ndarray [shape=(nb,), integer]
        Beat frames of the whole sequence (any order, duplicates ignored).
    start : int >= 0
        First frame of the window in the sequence.
    clip : ClipConfig

    Returns
    -------
    dict
        ``beat_frames (B,) int64``, ``beat_mask (B,) bool`` (every real beat, seed included),
        ``seed_beat_mask (B,) bool`` (the real seed beats; a subset of ``beat_mask``).

    Raises
    ------
    AudioError
        If ``beats`` is not a 1-D integer array or ``start`` is not a non-negative int.
    """
    beats = _check_frames(beats, name="beats")
    if isinstance(start, bool) or not isinstance(start, (int, np.integer)) or start < 0:
        raise AudioError(f"clip_beats: start must be a non-negative int frame, got {start!r}")
    rel = np.unique(beats) - int(start)
    rel = rel[(rel >= 0) & (rel < clip.clip_frames)]
    seed = rel[rel < clip.seed_frames][-clip.seed_beats:]
    follow = rel[rel >= clip.seed_frames][: clip.max_beats - clip.seed_beats]

    frames = np.zeros(clip.max_beats, dtype=np.int64)
    beat_mask = np.zeros(clip.max_beats, dtype=bool)
    seed_mask = np.zeros(clip.max_beats, dtype=bool)
    frames[: seed.size] = seed
    beat_mask[: seed.size] = True
    seed_mask[: seed.size] = True
    lo = clip.seed_beats
    frames[lo : lo + follow.size] = follow
    beat_mask[lo : lo + follow.size] = True
    return {"beat_frames": frames, "beat_mask": beat_mask, "seed_beat_mask": seed_mask}


def sample_at_frames(features: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Rows of ``features`` at ``frames``.

    Parameters
    ----------
    features : np.ndarray [shape=(T, ...)]
        Any per-frame array, e.g. ``mfcc (T, 60)`` or bones ``(T, 23, 3)``.
    frames : np.ndarray [shape=(B,), integer in [0, T)]

    Returns
    -------
    np.ndarray [shape=(B, ...)]

    Raises
    ------
    AudioError
        If ``frames`` is not 1-D integer or indexes outside ``[0, T)``.
    """
    features = np.asarray(features)
    if features.ndim < 1:
        raise AudioError("sample_at_frames: features must have a frame axis (T, ...), got a scalar")
    frames = _check_frames(frames, name="frames")
    n = features.shape[0]
    if frames.size and (frames.min() < 0 or frames.max() >= n):
        raise AudioError(
            f"sample_at_frames: frames must lie in [0, {n}), got [{frames.min()}, {frames.max()}]"
        )
    return features[frames]


def grid_beats(n_frames: int, *, fps: float, bpm: float = 120.0) -> np.ndarray:
    """Evenly spaced beats at ``bpm`` from frame 0, the fallback for beatless audio.

    Parameters
    ----------
    n_frames : int >= 0
    fps : float > 0
    bpm : float > 0

    Returns
    -------
    beats : np.ndarray [shape=(nb,), dtype=int64]
        ``round(k * 60 * fps / bpm)`` for k = 0, 1, ..., sorted, unique, < n_frames.

    Raises
    ------
    AudioError
        For a negative ``n_frames`` or a non-positive/non-finite ``fps`` or ``bpm``.
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 0:
        raise AudioError(f"grid_beats: n_frames must be a non-negative int, got {n_frames!r}")
    for name, value in (("fps", fps), ("bpm", bpm)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(value) or value <= 0:
            raise AudioError(f"grid_beats: {name} must be a positive finite number, got {value!r}")
    period = 60.0 * float(fps) / float(bpm)
    k = np.arange(int(math.ceil(n_frames / period)) + 1, dtype=np.float64)
    frames = np.unique(np.floor(k * period + 0.5).astype(np.int64))
    return frames[frames < n_frames]


def _check_frames(frames: Any, *, name: str) -> np.ndarray:
    frames = np.asarray(frames)
    if frames.ndim != 1:
        raise AudioError(f"{name} must be a 1-D array of frame indices, got shape {frames.shape}")
    if frames.size == 0:
        return frames.astype(np.int64)
    if not np.issubdtype(frames.dtype, np.integer):
        raise AudioError(f"{name} must hold integer frame indices, got dtype {frames.dtype}")
    return frames.astype(np.int64, copy=False)
