"""Three-stage training (BPS → RPS with RTC → trajectory), resumable and DDP-ready.

The objects here work without the CLI::

    from danceanyway.config import ModelConfig
    from danceanyway.training import TrainConfig, train

    train(cache_dir="cache", run_dir="runs/tiny", stage="all",
          model_config=ModelConfig.preset("tiny"), train_config=TrainConfig(bps_epochs=2, ...))
"""

from .config import ABLATIONS, STAGES, StageHyper, TrainConfig
from .loop import StageResult, StageTrainer
from .stages import BPSTrainer, RPSTrainer, TrajectoryTrainer
from .trainer import build_seed_bank, train, write_model_file

__all__ = [
    "ABLATIONS", "STAGES", "StageHyper", "TrainConfig", "StageTrainer", "BPSTrainer", "RPSTrainer",
    "TrajectoryTrainer", "StageResult", "train", "write_model_file", "build_seed_bank",
]
