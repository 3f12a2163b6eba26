"""Build the viewer page: the dances, their music and three.js in one HTML file.

The page opens from ``file://`` with no network and no server, so it can be mailed:

- three.js (``vendor/three``) is an import map of ``data:`` modules;
- each dance's joints are float32 in base64, inside ``<script id="dance-data">`` JSON, with the
  skeleton (joint names, parents) and the music's beat times;
- the music is cut to the dances' span and embedded as a ``data:`` mp3 in ``<audio id="music">``
  (the audio element's clock drives the motion: ``viewer.js``).

Shape legend: m frames, 24 joints.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import soundfile as sf

from ..audio import load_audio, load_features
from ..config import AudioConfig
from ..errors import AudioError, ConfigError, MotionFormatError
from ..genres import metadata_genre
from ..io import atomic_path, check_writable, signals_held
from ..skeleton import JOINT_NAMES, PARENTS

HERE = Path(__file__).resolve().parent
VENDOR = HERE / "vendor" / "three"
THREE_VERSION = "0.182.0"
#: What the viewer draws: joints and bones, or the package's skinned mannequin (a .glb per dance).
FIGURES = ("sticks", "mannequin")
MUSIC_RATE = 22050  # mono mp3 at 22.05 kHz: ~0.5 MB a minute, plenty for watching


@dataclass(frozen=True)
class ViewerDance:
    """One dance as the page shows it.

    Attributes
    ----------
    label : str
        Shown above the stage (a file name, "generated", "ground truth").
    joints : np.ndarray [shape=(m, 24, 3)] metres, y up
    fps : float
    beat_times : np.ndarray [shape=(nb,)] seconds from the dance's first frame (may be empty)
    music : Path or None
        The song it was danced to, and ``music_start`` the song time of frame 0.
    figure : bytes or None
        The dance as a ``.glb`` (a skinned character and its animation), shown by the
        mannequin figure; the motion layer makes it (``motion.formats.glb``).
    genre : str or None
        The genre it was danced in (its metadata's ``genre``; None for "auto" or none), shown in
        the page's title.
    """

    label: str
    joints: np.ndarray
    fps: float
    beat_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    music: Path | None = None
    music_start: float = 0.0
    figure: bytes | None = field(default=None, repr=False)
    genre: str | None = None


def dance_for_viewer(item: Any, *, label: str | None = None) -> ViewerDance:
    """A :class:`ViewerDance` from a generated ``Dance`` or a :class:`~danceanyway.motion.Motion`.

    A dance (or a dance npz read as a motion) brings its beats and its song (``metadata``
    ``music`` and ``start``); a Dance-with-Melody folder brings its song.
    """
    metadata = getattr(item, "metadata", None)
    source = getattr(item, "source", None)
    if metadata is None and isinstance(source, dict) and "metadata" in source:
        metadata, beats = source["metadata"], source["beat_times"]
    else:
        beats = getattr(item, "beat_times", np.zeros(0))
    music, start = getattr(item, "music", None), float(getattr(item, "music_start", 0.0) or 0.0)
    if metadata is not None and metadata.get("music"):
        music, start = _metadata_song(metadata, where=getattr(item, "path", None) or label or "dance")
    name = label or getattr(item, "name", None) or (Path(music).stem if music else "dance")
    return ViewerDance(label=str(name), joints=np.asarray(item.joints, dtype=np.float32),
                       fps=float(item.fps), beat_times=np.asarray(beats, dtype=np.float64),
                       music=None if music is None else Path(music), music_start=start,
                       genre=metadata_genre(metadata))


def page_title(title: str, dances: Sequence[ViewerDance]) -> str:
    """``title``, then the genres the dances were danced in (``"song · krump"``)."""
    genres = [g for g in dict.fromkeys(d.genre for d in dances) if g and g not in title]
    return " · ".join([title, ", ".join(genres)]) if genres else title


def _metadata_song(metadata: dict[str, Any], *, where: Any) -> tuple[Path, float]:
    """The song and start a dance's metadata names, checked: a path string and a finite start
    >= 0 (a crafted file's ``5``, ``"ten"``, ``[1]`` or 1e308 is one line naming it)."""
    music, start = metadata["music"], metadata.get("start") or 0.0
    if not isinstance(music, str):
        raise MotionFormatError(f"{where}: metadata 'music' is a {type(music).__name__}, expected a file path")
    if isinstance(start, bool) or not isinstance(start, (int, float)) or not math.isfinite(start) \
            or not 0 <= start < 1e6:
        raise MotionFormatError(f"{where}: metadata 'start' {start!r:.40}, expected seconds >= 0")
    return Path(music), float(start)


def build_page(dances: Sequence[ViewerDance], *, title: str, music: str | os.PathLike | None = None,
               music_start: float | None = None, figure: str = "sticks") -> str:
    """The page (module docstring) for ``dances``, side by side and in lock step.

    ``music`` (default: the first dance's song) plays from ``music_start`` (default: that
    dance's start in its song, else 0). A dance without beats takes the music's. ``figure``
    is ``"sticks"`` (joints and bones) or ``"mannequin"`` (each dance's ``figure`` .glb).
    """
    if not dances:
        raise MotionFormatError("viewer: no dance to show")
    if figure not in FIGURES:
        raise ConfigError(f"figure={figure!r}: expected one of {', '.join(FIGURES)}")
    if figure == "mannequin" and any(d.figure is None for d in dances):
        raise ConfigError("viewer: the mannequin needs every dance's .glb (ViewerDance.figure)")
    for d in dances:
        if d.joints.ndim != 3 or d.joints.shape[1:] != (24, 3) or len(d.joints) == 0 \
                or not np.isfinite(d.joints).all():
            raise MotionFormatError(f"{d.label}: joints must be finite with shape (m>0, 24, 3), got {d.joints.shape}")
    first = dances[0]
    song = Path(music) if music is not None else first.music
    start = float(music_start if music_start is not None else (first.music_start if music is None else 0.0))
    duration = max(len(d.joints) / d.fps for d in dances)
    beats = next((d.beat_times for d in dances if len(d.beat_times)), np.zeros(0))
    audio_uri = ""
    if song is not None:
        audio_uri, beats = _music(song, start=start, duration=duration, beats=beats)
    beats = beats[(beats >= 0) & (beats <= duration)]  # the timeline marks only the dances' span
    data = {
        "joint_names": list(JOINT_NAMES), "parents": list(PARENTS),
        "beats": [round(float(b), 4) for b in beats], "figure": figure,
        "dances": [{"label": d.label, "fps": d.fps, "frames": int(len(d.joints)),
                    "joints": base64.b64encode(np.ascontiguousarray(d.joints, dtype="<f4").tobytes()).decode(),
                    **({"glb": base64.b64encode(d.figure).decode()} if figure == "mannequin" else {})}
                   for d in dances],
    }
    return _TEMPLATE.format(
        title=html.escape(page_title(title, dances)), css=(HERE / "viewer.css").read_text(encoding="utf-8"),
        importmap=json.dumps({"imports": _three_modules(loader=figure == "mannequin")}),
        audio=f'<audio id="music" preload="auto" src="{audio_uri}"></audio>' if audio_uri else '<audio id="music"></audio>',
        data=json.dumps(data).replace("<", "\\u003c"),  # no "</script>" or "<!--" in the JSON
        script=(HERE / "viewer.js").read_text(encoding="utf-8").replace("</", "<\\/"),
        version=THREE_VERSION,
    )


def write_page(path: str | os.PathLike, dances: Sequence[ViewerDance], *, title: str | None = None,
               music: str | os.PathLike | None = None, music_start: float | None = None,
               figure: str = "sticks", overwrite: bool = False) -> Path:
    """Write :func:`build_page` to ``path`` atomically (refusing an existing file unless ``overwrite``)."""
    path = check_writable(path, overwrite=overwrite)
    page = build_page(dances, title=title or path.stem, music=music, music_start=music_start, figure=figure)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return path


def _three_modules(*, loader: bool = False) -> dict[str, str]:
    """three.js, OrbitControls and, with ``loader``, the GLTFLoader (and its one helper module)."""
    def uri(text: str) -> str:
        return "data:text/javascript;base64," + base64.b64encode(text.encode("utf-8")).decode()

    core = (VENDOR / "three.core.min.js").read_text(encoding="utf-8")
    module = (VENDOR / "three.module.min.js").read_text(encoding="utf-8")
    module = module.replace('"./three.core.min.js"', '"three/core"')  # data: modules have no folder
    orbit = (VENDOR / "OrbitControls.js").read_text(encoding="utf-8")
    modules = {"three": uri(module), "three/core": uri(core), "three/addons/OrbitControls.js": uri(orbit)}
    if loader:
        gltf = (VENDOR / "GLTFLoader.js").read_text(encoding="utf-8").replace(
            "'../utils/BufferGeometryUtils.js'", "'three/addons/utils/BufferGeometryUtils.js'")
        modules["three/addons/loaders/GLTFLoader.js"] = uri(gltf)
        modules["three/addons/utils/BufferGeometryUtils.js"] = uri(
            (VENDOR / "BufferGeometryUtils.js").read_text(encoding="utf-8"))
    return modules


def _music(song: Path, *, start: float, duration: float, beats: np.ndarray) -> tuple[str, np.ndarray]:
    """The song from ``start`` for ``duration`` s as a data: URI, and the beats to mark."""
    if not Path(song).is_file():
        raise AudioError(f"{song}: music file not found")
    y = load_audio(song, sample_rate=MUSIC_RATE)
    clip = y[int(round(start * MUSIC_RATE)): int(round((start + duration) * MUSIC_RATE))]
    if clip.size == 0:
        raise AudioError(f"{song}: no audio from {start:.2f} s (the song lasts {y.size / MUSIC_RATE:.2f} s)")
    buf = io.BytesIO()
    with signals_held():  # libsndfile's write callback would swallow a Ctrl-C (io.signals_held)
        try:
            sf.write(buf, clip, MUSIC_RATE, format="MP3")
            mime = "audio/mpeg"
        except (sf.LibsndfileError, TypeError, ValueError):  # a libsndfile without mp3 encoding
            buf = io.BytesIO()
            sf.write(buf, clip, MUSIC_RATE, format="WAV", subtype="PCM_16")
            mime = "audio/wav"
    if not len(beats):
        beats = _song_beats(song, start=start, duration=duration)
    return f"data:{mime};base64," + base64.b64encode(buf.getvalue()).decode(), beats


def _song_beats(song: Path, *, start: float, duration: float) -> np.ndarray:
    """The beats ``generate`` would mark (the same tracker, at the model rate), in seconds."""
    config = AudioConfig()
    total = len(load_audio(song, sample_rate=config.sample_rate)) / config.sample_rate
    end = min(total, start + duration)
    if end - start < 1.0 / config.fps:
        return np.zeros(0)
    return np.asarray(load_features(song, config=config, start=start, end=end).beats, dtype=np.float64) / config.fps


_TEMPLATE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="danceanyway viewer (three.js {version})">
<title>{title}</title>
<style>
{css}</style>
<script type="importmap">{importmap}</script>
</head>
<body>
<header><h1>{title}</h1><div id="labels"></div></header>
<canvas id="stage"></canvas>
<div id="controls">
  <button id="toggle" type="button">Play</button>
  <div id="track"><div id="beats"></div><input id="timeline" type="range" min="0" max="1" step="0.001" value="0" aria-label="time"></div>
  <span id="time">0.00 s</span>
  <label>speed <select id="speed"><option value="0.25">0.25×</option><option value="0.5">0.5×</option><option value="1" selected>1×</option><option value="1.5">1.5×</option><option value="2">2×</option></select></label>
  <label><input id="follow" type="checkbox"> follow</label>
  <span class="keys">space play/pause · ←/→ 1 s · drag to orbit · wheel to zoom</span>
</div>
{audio}
<script id="dance-data" type="application/json">{data}</script>
<script type="module">
{script}</script>
</body>
</html>
"""
