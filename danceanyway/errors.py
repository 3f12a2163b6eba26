"""One exception family for everything a user can get wrong.

The CLI turns any :class:`DanceAnyWayError` into a single line on stderr and a non-zero exit;
anything else is a bug and keeps its traceback.
"""


class DanceAnyWayError(Exception):
    """Base class of every error this package raises for bad input or bad state."""


class AudioError(DanceAnyWayError):
    """An audio file is missing, unreadable, empty, non-finite or too short."""


class MotionFormatError(DanceAnyWayError):
    """A motion file (AIST++ pkl, npz, BVH) is missing, malformed or of the wrong kind."""


class DatasetError(DanceAnyWayError):
    """A dataset folder or cache is inconsistent (missing splits, music, sequences)."""


class ConfigError(DanceAnyWayError):
    """A configuration has unknown keys or invalid values."""


class CheckpointError(DanceAnyWayError):
    """A checkpoint is missing, corrupt or incompatible with this version."""


class OutputExistsError(DanceAnyWayError):
    """An output file exists and overwriting was not allowed."""
