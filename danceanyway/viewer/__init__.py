"""The browser viewer: a dance (or several, side by side) as one self-contained HTML page.

:func:`build_page` returns the page; ``danceanyway view`` and the ``html`` output format write it.
The renderer is three.js, vendored in ``vendor/three`` with its licence.
"""

from .page import FIGURES, ViewerDance, build_page, dance_for_viewer, write_page

__all__ = ["FIGURES", "ViewerDance", "build_page", "dance_for_viewer", "write_page"]
