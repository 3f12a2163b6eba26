"""The ``.mp4`` format: a dance rendered as a video with its song (write only).

The rendering itself (matplotlib frames piped to ffmpeg) is :mod:`danceanyway.export.video`;
this module gives it the dance's joints, rate and music.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import AudioError
from ...export.video import encode_video
from ..core import Exportable, check_joints
from . import MotionFormat


def write(path: Path, dance: Exportable) -> None:
    """Render ``dance`` at its output rate into ``path``, with the song cut at the dance's start."""
    music = dance.metadata.get("music")
    if music is not None and not Path(music).is_file():
        raise AudioError(f"{music}: audio file not found")
    encode_video(path, joints=check_joints(np.asarray(dance.joints), name=str(path), min_frames=1),
                 fps=dance.fps, audio_path=None if music is None else Path(music),
                 audio_start=float(dance.metadata.get("start") or 0.0),
                 title=None if music is None else Path(music).stem)


FORMAT = MotionFormat(name="mp4", suffixes=(".mp4",), read=None, write=write,
                      describe="an .mp4 video (written only)")
