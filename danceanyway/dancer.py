"""The one generation session: :class:`Dancer` loads a model, its device and its seed bank once;
its :class:`Take` (the options of a dance, checked once) dances songs, whole or as a stream.

    >>> from danceanyway import Dancer
    >>> dancer = Dancer()                                     # the bundled model
    >>> dance = dancer.dance("song.wav", seed=1, genre="waltz")
    >>> for piece in dancer.stream("song.wav", seed=1, genre="waltz"):
    ...     show(piece)            # a Dance of its own span; piece.metadata["piece"]["start"] s

``danceanyway.generate``, the ``generate`` command, ``evaluate``'s protocol and the scripts all
dance through here: nothing else loads a model for generation or picks a seed.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Any, Iterator

from .dance import Dance
from .inputs import check_genre, check_genre_input, check_model_options, check_music, check_take_options
from .model_file import LoadedModel, as_loaded, read_model_file
from .pipeline import dance_song, join_pieces, song_key, stream_song
from .seeds import SeedMotion, bank_seed, genre_bank, load_seed

__all__ = ["Dancer", "Take", "TakeOptions", "generate", "join_pieces", "take_options"]


class Dancer:
    """A model ready to dance, loaded once.

    Parameters
    ----------
    checkpoint : path, optional
        Model file (``kind="model"``); default the bundled ``assets/demo.pt``.
    device : "auto", "cpu", "cuda[:N]" or torch.device
    model : LoadedModel or DanceAnyWayModel, optional
        An already loaded model instead of ``checkpoint``.

    Raises
    ------
    CheckpointError, ConfigError
        Naming the file or the argument.
    """

    def __init__(self, checkpoint: str | os.PathLike | None = None, device: Any = "auto", *,
                 model: Any = None) -> None:
        dev = check_model_options(checkpoint=checkpoint, device=device, model=model)
        self.loaded: LoadedModel = as_loaded(model, dev) if model is not None else read_model_file(checkpoint, dev)

    @property
    def device(self) -> Any:
        return self.loaded.device

    def take(self, *, seed: int = 0, genre: str | None = None, start: float | None = None,
             end: float | None = None, fps: int = 30, seed_motion: str | os.PathLike | None = None,
             travel: str = "feet", song_take: bool = True) -> "Take":
        """The options of a dance, checked once, for as many songs as it dances.

        Parameters
        ----------
        seed : int
            With the song (its file's bytes), draws the take: the seed-bank window, the noise
            and the clock phase. The same song and seed give the same dance.
        genre : str, optional
            The genre to dance (``danceanyway.genres.GENRES`` or the datasets' codes, any
            case); None: the music decides (metadata ``genre`` "auto").
        start, end : float, optional
            Seconds: dance ``[start, end)`` of the song only.
        fps : int
            Output frame rate, a multiple of the model's 10 fps (10, 30, 60).
        seed_motion : None, "idle" or path
            The first 2 s: None draws from the model's seed bank (the idle pose if it has
            none), ``"idle"`` a standing pose, or an AIST++ ``.pkl``, a ``.npz``, a ``.bvh``
            or a Dance-with-Melody folder.
        travel : {"feet", "predictor"}
            What moves the dancer over the floor: its stance foot, or the paper's trajectory
            predictor alone.
        song_take : bool
            Draw the take from the seed and the song (True, every dance of the package) or
            from the seed alone (the evaluation protocol's, whose seeds differ per sequence).

        Raises
        ------
        ConfigError, MotionFormatError
            Naming the option and the value received.
        """
        return self.take_of(take_options(seed=seed, genre=genre, start=start, end=end, fps=fps,
                                         seed_motion=seed_motion, travel=travel, song_take=song_take))

    def take_of(self, options: "TakeOptions") -> "Take":
        """:meth:`take` for options already checked (:func:`take_options`: a command checks
        them before it loads the model)."""
        check_genre_input(self.loaded, options.genre)
        bank = genre_bank(self.loaded.seed_bank, options.genre)
        seed_src = None
        if options.seed_motion is not None or bank is None:
            seed_src = load_seed(options.seed_motion, seed_frames=self.loaded.clip_config.seed_frames,
                                 model_fps=self.loaded.audio_config.fps)
        if options.seed_motion is None and bank is None:
            warnings.warn("the model has no seed bank; starting from the idle pose", UserWarning, stacklevel=3)
        return Take(loaded=self.loaded, options=options, seed_src=seed_src, bank=bank)

    def dance(self, music: str | os.PathLike, *, seed: int = 0, genre: str | None = None,
              start: float | None = None, end: float | None = None, fps: int = 30,
              seed_motion: str | os.PathLike | None = None, travel: str = "feet",
              progress: bool = False) -> Dance:
        """The dance of a music file of any length (the options are :meth:`take`'s; ``progress``
        shows a bar over windows)."""
        return self.take(seed=seed, genre=genre, start=start, end=end, fps=fps, seed_motion=seed_motion,
                         travel=travel).dance(music, progress=progress)

    def stream(self, music: str | os.PathLike, *, seed: int = 0, genre: str | None = None,
               start: float | None = None, end: float | None = None, fps: int = 30,
               seed_motion: str | os.PathLike | None = None, travel: str = "feet",
               progress: bool = False) -> Iterator[Dance]:
        """:meth:`dance` piece by piece, as its windows are made (:meth:`Take.stream`)."""
        return self.take(seed=seed, genre=genre, start=start, end=end, fps=fps, seed_motion=seed_motion,
                         travel=travel).stream(music, progress=progress)


@dataclass(frozen=True)
class TakeOptions:
    """The options of a take, checked (:func:`take_options`)."""

    seed: int
    genre: str | None
    start: float | None
    end: float | None
    fps: int
    seed_motion: str | os.PathLike | None
    travel: str
    song_take: bool


def take_options(*, seed: int = 0, genre: str | None = None, start: float | None = None, end: float | None = None,
                 fps: int = 30, seed_motion: str | os.PathLike | None = None, travel: str = "feet",
                 song_take: bool = True) -> TakeOptions:
    """The options of :meth:`Dancer.take`, checked without a model (one line naming the first
    that is wrong)."""
    check_take_options(seed_motion=seed_motion, start=start, end=end, fps=fps, seed=seed, travel=travel)
    return TakeOptions(seed=int(seed), genre=check_genre(genre), start=start, end=end, fps=int(fps),
                       seed_motion=seed_motion, travel=travel, song_take=bool(song_take))


@dataclass(frozen=True)
class Take:
    """The checked options of a dance (:meth:`Dancer.take`), with its first 2 s: a file's or
    the idle pose (``seed_src``), or drawn for each song from the seed ``bank``."""

    loaded: LoadedModel
    options: TakeOptions
    seed_src: SeedMotion | None
    bank: Any

    def first_seconds(self, key: int | None) -> SeedMotion:
        """The dance's first 2 s for the song of ``key`` (:func:`~danceanyway.pipeline.song_key`)."""
        if self.seed_src is not None:
            return self.seed_src
        return bank_seed(self.bank, seed=self.options.seed, seed_frames=self.loaded.clip_config.seed_frames,
                         song_key=key)

    def _song(self, music: Any) -> tuple[SeedMotion, dict[str, Any]]:
        """The first 2 s and the other arguments of a dance of ``music`` (checked)."""
        o = self.options
        key = song_key(music) if o.song_take else None
        return self.first_seconds(key), dict(start=o.start, end=o.end, fps=o.fps, seed=o.seed, travel=o.travel,
                                             genre=o.genre, key=key)

    def dance(self, music: str | os.PathLike, *, progress: bool = False) -> Dance:
        """The whole dance of ``music``.

        Raises
        ------
        AudioError
            Naming the file.
        """
        return self.dance_checked(check_music(music), progress=progress)

    def dance_checked(self, music: Any, *, progress: bool = False, ahead: Any = None) -> Dance:
        """:meth:`dance` of a path already checked by ``inputs.check_music`` (a batch checks
        every song before any work, :mod:`danceanyway.batch`); ``ahead``: a
        :class:`~danceanyway.song.FeaturesAhead` that may hold the song's features."""
        seed_src, args = self._song(music)
        return dance_song(music, self.loaded, seed_src, progress=progress, ahead=ahead, **args)

    def stream(self, music: str | os.PathLike, *, progress: bool = False) -> Iterator[Dance]:
        """The dance of ``music`` piece by piece, as its windows are made: each piece a
        :class:`Dance` of its own span (``metadata["piece"]``: its index, first model frame and
        start in seconds from the dance's start); :func:`join_pieces` of them is :meth:`dance`'s
        dance, bit for bit. The first piece is the first 7 s, after the first four windows
        (docs/design/pipeline.md#streaming). The music is checked before the first piece."""
        music = check_music(music)
        seed_src, args = self._song(music)
        return stream_song(music, self.loaded, seed_src, progress=progress, **args)


def generate(music: str | os.PathLike, *, checkpoint: str | os.PathLike | None = None,
             seed_motion: str | os.PathLike | None = None, start: float | None = None,
             end: float | None = None, fps: int = 30, seed: int = 0, device: Any = "auto",
             model: Any = None, travel: str = "feet", genre: str | None = None,
             progress: bool = False) -> Dance:
    """Generate a beat-aligned dance for a music file of any length.

    Parameters
    ----------
    music : path
        Audio file (wav, flac, ogg, mp3; any rate, mono or stereo).
    checkpoint : path, optional
        Model file (``kind="model"``); default the bundled ``assets/demo.pt``.
    seed_motion : None, "idle" or path
        The first 2 s of the dance: ``None`` draws from the model file's seed bank (the idle
        pose if it has none), ``"idle"`` a neutral standing pose, or an AIST++ motion ``.pkl``,
        a danceanyway ``.npz`` or a ``.bvh`` file.
    start, end : float, optional
        Seconds: dance to ``[start, end)`` of the song only (``0 <= start < end <= duration``).
    fps : int
        Output frame rate, a multiple of the model's 10 fps (10, 30, 60).
    seed : int
        With the song (its file's bytes), draws the take: the seed-bank window, the noise and
        the clock phase. The same song and seed give the same dance; a re-encoded copy of a
        song is another song.
    device : "auto", "cpu", "cuda[:N]" or torch.device
    model : LoadedModel or DanceAnyWayModel, optional
        An already loaded model (reused across songs); exclusive with ``checkpoint``.
    travel : {"feet", "predictor"}
        Where the pelvis' travel over the floor comes from: the stance foot (default; the
        dancer moves as its steps carry it) or the paper's trajectory predictor alone.
    genre : str, optional
        The genre to dance (``danceanyway.genres.GENRES``: ``"krump"``, ``"waltz"``, ...; the
        datasets' codes such as ``"KR"`` too, any case). None: the music decides (the model's
        "no genre" input); the metadata's ``genre`` is then ``"auto"``. Needs a model trained with
        genres (the bundled one is).
    progress : bool
        Show a progress bar over windows.

    Returns
    -------
    Dance

    ``Dancer(checkpoint, device).dance(music, ...)``: a session that dances many songs loads
    the model once.

    Raises
    ------
    AudioError, CheckpointError, MotionFormatError, ConfigError
        Each naming the argument or file and the value received.
    """
    music = check_music(music)  # every argument before the model loads
    options = take_options(seed=seed, genre=genre, start=start, end=end, fps=fps, seed_motion=seed_motion,
                           travel=travel)
    return Dancer(checkpoint, device, model=model).take_of(options).dance_checked(music, progress=progress)
