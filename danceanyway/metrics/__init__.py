"""Evaluation metrics exactly as published tables compute them (numpy, scipy, librosa only).

Kinetic and geometric features, FID and diversity with GT-only normalisation, the beat
alignment score, physical foot contact, and the protocol of Table 1 (read, score per motion,
aggregate, one table).
"""

import importlib
from typing import Any

# numpy only, and named like their modules (``pfc``): imported now
from .geometric import FEATURE_NAMES as GEOMETRIC_FEATURE_NAMES
from .geometric import geometric_features, geometric_frame_features
from .kinetic import kinetic_features
from .pfc import pfc

# The other exports load on first use (PEP 562): ``generate`` asks only the genre classifier
# (``metrics.genre``: numpy), and the evaluation driver's scipy and tqdm cost a process ~0.5 s.
# (No lazy name may be a submodule's: importing the submodule would replace it.)
_EXPORTS: dict[str, tuple[str, str]] = {
    **{name: (".beat", name) for name in ("beat_alignment_score", "motion_beats", "motion_velocity",
                                         "music_beats_from_audio", "plot_beat_alignment")},
    **{name: (".evaluate", name) for name in ("PROTOCOL_FPS", "BeatCache", "MotionScores", "aggregate_scores",
                                             "evaluate_folders", "find_music", "markdown_table",
                                             "motion_scores", "protocol_features", "root_zeroed")},
    **{name: (".stats", name) for name in ("diversity", "fid", "normalize")},
}


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, attr = _EXPORTS[name]
    value = getattr(importlib.import_module(module, __name__), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "GEOMETRIC_FEATURE_NAMES", "PROTOCOL_FPS", "BeatCache", "MotionScores", "aggregate_scores",
    "beat_alignment_score", "diversity", "evaluate_folders", "fid", "find_music", "geometric_features",
    "geometric_frame_features", "kinetic_features", "markdown_table", "motion_beats", "motion_scores",
    "motion_velocity", "music_beats_from_audio", "normalize", "pfc", "plot_beat_alignment",
    "protocol_features", "root_zeroed",
]
