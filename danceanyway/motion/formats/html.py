"""The ``.html`` format: a dance in the browser viewer, one self-contained page (write only).

The page itself (three.js, the embedded dance and music, the controls) is
:mod:`danceanyway.viewer`; ``danceanyway view`` shows several dances side by side.
"""

from __future__ import annotations

from pathlib import Path

import dataclasses

from ...viewer import build_page, dance_for_viewer
from ..core import Exportable
from . import MotionFormat
from .glb import glb_bytes


def write(path: Path, dance: Exportable, *, figure: str = "sticks") -> None:
    """The viewer page of ``dance`` with its song, written to ``path`` directly; ``figure``
    ``"mannequin"`` embeds the dance's ``.glb`` and shows it on the package's mannequin."""
    shown = dance_for_viewer(dance)
    if figure == "mannequin":
        shown = dataclasses.replace(shown, figure=glb_bytes(dance))
    path.write_text(build_page([shown], title=shown.label, figure=figure), encoding="utf-8")


FORMAT = MotionFormat(name="html", suffixes=(".html",), read=None, write=write,
                      describe="an .html viewer page (written only)", options=("figure",))
