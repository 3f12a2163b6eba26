"""The ``.mp4`` format: a dance rendered as a video with its song (write only).

The rendering itself (matplotlib frames piped to ffmpeg) is :mod:`danceanyway.export.video`;
this module gives it the dance's joints, rate and music.
"""

from __future__ import annotations

from pathlib import Path

from ...export.video import render_video
from ..core import Exportable
from . import MotionFormat


def write(path: Path, dance: Exportable, *, overwrite: bool) -> Path:
    """Render ``dance`` at its output rate, with the song cut at the dance's start."""
    music = dance.metadata.get("music")
    render_video(path, joints=dance.joints, fps=dance.fps,
                 audio_path=None if music is None else Path(music),
                 audio_start=float(dance.metadata.get("start") or 0.0),
                 title=None if music is None else Path(music).stem, overwrite=overwrite)
    return path


FORMAT = MotionFormat(name="mp4", suffixes=(".mp4",), read=None, write=write,
                      describe="an .mp4 video (written only)")
