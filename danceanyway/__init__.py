"""danceanyway: music in, beat-aligned 3D dance out (DanceAnyWay, AAAI'24).

The core (skeleton, audio, data, metrics) imports without torch; ``generate`` and the models
load torch lazily.
"""

from .version import __version__

__all__ = ["__version__", "generate", "Dance", "Dancer", "retarget", "DanceAnyWayError"]


def __getattr__(name):  # lazy: keep `import danceanyway` light
    if name in ("generate", "Dancer"):
        from . import dancer

        return getattr(dancer, name)
    if name == "Dance":
        from .dance import Dance

        return Dance
    if name == "retarget":
        from .dance import retarget

        return retarget
    if name == "DanceAnyWayError":
        from .errors import DanceAnyWayError

        return DanceAnyWayError
    raise AttributeError(f"module 'danceanyway' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
