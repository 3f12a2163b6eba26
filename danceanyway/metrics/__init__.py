"""Evaluation metrics exactly as published tables compute them (numpy, scipy, librosa only).

Kinetic and geometric features, FID and diversity with GT-only normalisation, the beat
alignment score, physical foot contact, and the protocol of Table 1 (read, score per motion,
aggregate, one table).
"""

from .beat import (
    beat_alignment_score, motion_beats, motion_velocity, music_beats_from_audio, plot_beat_alignment,
)
from .evaluate import (
    PROTOCOL_FPS,
    BeatCache,
    MotionScores,
    aggregate_scores,
    evaluate_folders,
    find_music,
    markdown_table,
    motion_scores,
    protocol_features,
    root_zeroed,
)
from .geometric import FEATURE_NAMES as GEOMETRIC_FEATURE_NAMES
from .geometric import geometric_features, geometric_frame_features
from .kinetic import kinetic_features
from .pfc import pfc
from .stats import diversity, fid, normalize

__all__ = [
    "GEOMETRIC_FEATURE_NAMES", "PROTOCOL_FPS", "BeatCache", "MotionScores", "aggregate_scores",
    "beat_alignment_score", "diversity", "evaluate_folders", "fid", "find_music", "geometric_features",
    "geometric_frame_features", "kinetic_features", "markdown_table", "motion_beats", "motion_scores",
    "motion_velocity", "music_beats_from_audio", "normalize", "pfc", "plot_beat_alignment",
    "protocol_features", "root_zeroed",
]
