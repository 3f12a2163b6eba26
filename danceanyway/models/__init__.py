"""The DanceAnyWay networks: BPS, RPS generator + discriminator, trajectory predictor.

Shape legend: b batch, T frames (10 fps), B beat slots, 23 bones x 3 (unit vectors).
"""

from .bps import BPS
from .encoders import AudioConvEncoder, PoseEncoder, bone_adjacency, part_adjacency, sinusoidal_encoding
from .model import (NETWORKS, DanceAnyWayModel, count_parameters, example_inputs, forward_flops,
                    model_summary)
from .rps import Discriminator, RPSGenerator, scatter_beat_poses
from .trajectory import TrajectoryPredictor

__all__ = [
    "BPS", "RPSGenerator", "Discriminator", "TrajectoryPredictor", "DanceAnyWayModel",
    "AudioConvEncoder", "PoseEncoder", "bone_adjacency", "part_adjacency", "sinusoidal_encoding",
    "scatter_beat_poses", "NETWORKS", "model_summary", "forward_flops", "count_parameters",
    "example_inputs",
]
