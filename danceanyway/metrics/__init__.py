"""Evaluation metrics exactly as published tables compute them (numpy, scipy, librosa only).

Kinetic and geometric features, FID and diversity with GT-only normalisation, the beat
alignment score, physical foot contact, and the folder-level protocol of Table 1.
"""

from .beat import beat_alignment_score, motion_beats, motion_velocity, music_beats_from_audio
from .evaluate import (
    PROTOCOL_FPS,
    evaluate_folders,
    find_music,
    format_table,
    plot_beat_alignment,
    protocol_features,
    root_zeroed,
)
from .geometric import FEATURE_NAMES as GEOMETRIC_FEATURE_NAMES
from .geometric import geometric_features, geometric_frame_features
from .kinetic import kinetic_features
from .motion_io import Motion, load_motion, load_motion_folder, resample_joints
from .pfc import pfc
from .stats import diversity, fid, normalize

__all__ = [
    "GEOMETRIC_FEATURE_NAMES", "Motion", "PROTOCOL_FPS", "beat_alignment_score", "diversity",
    "evaluate_folders", "fid", "find_music", "format_table", "geometric_features",
    "geometric_frame_features", "kinetic_features", "load_motion", "load_motion_folder",
    "motion_beats", "motion_velocity", "music_beats_from_audio", "normalize", "pfc",
    "plot_beat_alignment", "protocol_features", "resample_joints", "root_zeroed",
]
