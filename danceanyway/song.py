"""A song as the windows see it: the span cut, padded with silence to whole windows, and its
features. Computed here, or ahead in a second process while the model loads.

A cold ``generate`` spends about 3 s importing librosa (its numba code, loaded from the cache)
and 0.5 s on the features of a 3-minute song, and about 2 s importing torch and loading the
model. The two need nothing of each other, so the command forks one worker as it starts
(:func:`start_worker`, before it imports anything heavy): the worker imports librosa while the
command parses its arguments, imports torch and loads the model, and :class:`FeaturesAhead`
hands it every song, in order, so it makes song k + 1's features while the command dances song
k. The numbers are the same: the same function runs.

Only a fork helps (a fresh interpreter would import librosa anew, where this process may have
it already), and a fork is safe only from a process with one thread and no torch (no lock held
by another thread is inherited held): a command at its start. Anywhere else (a library user's
process, the tests, macOS and Windows, one CPU) nothing runs ahead and the features are
made where they are needed, as before.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .audio import AudioFeatures, extract_features, load_audio, song_span
from .clock import StageClock
from .config import AudioConfig, ClipConfig
from .errors import AudioError

__all__ = ["FeaturesAhead", "SongAudio", "song_audio"]


@dataclass
class SongAudio:
    """The selected span of a song, padded with silence to whole windows, and its features.

    ``i0`` is the excerpt's first sample and ``first`` its first model frame in the whole song;
    ``n`` model frames of song, ``total`` frames covered by the windows starting at ``starts``.
    """

    i0: int
    first: int
    n: int
    starts: np.ndarray
    total: int
    feats: AudioFeatures


def song_audio(music: str | os.PathLike, *, audio: AudioConfig, clip: ClipConfig, start: float | None,
               end: float | None, clock: StageClock | None = None) -> SongAudio:
    """Load the audio, cut ``[start, end)``, pad to whole windows, extract the features.

    ``clock`` (a :class:`~danceanyway.clock.StageClock`) times the ``audio`` and ``features``
    stages. :class:`AudioError` names the file.
    """
    from .windows import window_starts  # scipy.ndimage: not at the import, which a command does first

    clock = StageClock() if clock is None else clock
    with clock("audio"):
        y = load_audio(music, sample_rate=audio.sample_rate)
    with clock("features"):
        i0, i1 = song_span(len(y), audio.sample_rate, start=start, end=end, path=music)
        y = y[i0:i1]
        n = len(y) // audio.hop_length
        if n < 1:
            raise AudioError(f"{music}: the selected audio lasts {len(y) / audio.sample_rate:.3f} s, shorter "
                             f"than one motion frame ({1 / audio.fps:.3f} s)")
        starts = window_starts(n, clip=clip)
        total = int(starts[-1]) + clip.clip_frames
        padded = np.zeros(total * audio.hop_length, dtype=np.float32)
        padded[: n * audio.hop_length] = y[: n * audio.hop_length]
        feats = extract_features(padded, config=audio)
        if feats.n_frames != total:
            raise AudioError(f"{music}: features have {feats.n_frames} frames, expected {total}")
    return SongAudio(i0=i0, first=int(round(i0 / audio.hop_length)), n=n, starts=starts, total=total, feats=feats)


class FeaturesAhead:
    """:func:`song_audio` of each of ``music``, in order, in the worker of :func:`start_worker`
    (started now if it was not, where :func:`can_run_ahead`).

    :meth:`get` returns a song's result once, if it was computed for the same configs without
    a warning or an error, and None otherwise: the caller then computes it itself, so every
    message and warning comes from this process, as without the worker. ``close`` (or the
    ``with`` block's end) stops the worker.
    """

    def __init__(self, music: Sequence[str | os.PathLike], *, start: float | None, end: float | None,
                 audio: AudioConfig | None = None, clip: ClipConfig | None = None) -> None:
        self._configs = (audio or AudioConfig(), clip or ClipConfig())
        self._jobs: dict[str, Any] = {}
        start_worker()
        self._pool = _take_worker()
        if self._pool is None:
            return
        for item in music:
            self._jobs.setdefault(str(item), self._pool.apply_async(
                _song_audio_or_none, (item,), dict(audio=self._configs[0], clip=self._configs[1], start=start,
                                                   end=end)))

    def get(self, music: str | os.PathLike, *, audio: AudioConfig, clip: ClipConfig) -> SongAudio | None:
        job = self._jobs.pop(str(music), None)
        if job is None or (audio, clip) != self._configs:
            return None
        try:
            return job.get()
        except Exception:  # the worker died (killed, out of memory): compute it here
            return None

    def close(self) -> None:
        if self._pool is not None:
            _stop(self._pool)
            self._pool = None

    def __enter__(self) -> "FeaturesAhead":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


#: The worker forked by start_worker and not yet taken by a FeaturesAhead.
_WORKER: Any = None


def can_run_ahead() -> bool:
    """Whether a worker can run ahead here: Linux (fork is its way; macOS's system libraries are
    not fork-safe, Windows has none), two CPUs or more, one thread and no torch."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return (sys.platform.startswith("linux") and cpus > 1 and threading.active_count() == 1
            and "torch" not in sys.modules)


def start_worker() -> None:
    """Fork the features worker now, where :func:`can_run_ahead` (once); it starts importing
    librosa at once. :func:`stop_worker` stops it if no :class:`FeaturesAhead` took it."""
    global _WORKER
    if _WORKER is None and can_run_ahead():
        _WORKER = multiprocessing.get_context("fork").Pool(1, initializer=_worker_start)


def stop_worker() -> None:
    """Stop a worker that :func:`start_worker` forked and no :class:`FeaturesAhead` took."""
    pool = _take_worker()
    if pool is not None:
        _stop(pool)


def _take_worker() -> Any:
    global _WORKER
    pool, _WORKER = _WORKER, None
    return pool


def _stop(pool: Any) -> None:
    pool.terminate()
    pool.join()


def _worker_start() -> None:
    # Ctrl-C is the parent's to handle (it stops the worker, with SIGTERM, which ends it as the
    # default does); the worker must not print a trace.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    import librosa.feature  # noqa: F401  (the import is the slow part: start it before any song)
    import librosa.onset  # noqa: F401,F811

    from .audio import librosa_beat

    librosa_beat()


def _song_audio_or_none(music: str | os.PathLike, **kwargs: Any) -> SongAudio | None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = song_audio(music, **kwargs)
        except Exception:
            return None
    return None if caught else result
