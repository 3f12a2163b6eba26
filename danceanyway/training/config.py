"""Training hyper-parameters: one frozen config, the paper's values by default (§4.2 / App. A).

BPS and RPS (generator and discriminator) use Adam with β = (0.5, 0.99), lr 1e-4, batch 8, for
500 and 250 epochs; the trajectory predictor Adam with β = (0.8, 0.99), lr 1e-5, batch 8, for
700 epochs. The learning rate is constant: the paper names no schedule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from ..config import ABLATIONS, RECIPES, STAGES, ModelConfig, _Config
from ..errors import ConfigError
from ..genres import GENRES
from ..losses import LossWeights
DANCE_MS_WEIGHT = 10.0
# "dance": the GAN term of RPS at 0.5, ten times the paper's 0.05: at the paper's weight the
# generator averages the step's phase away (straight legs, a dancer on the spot); at 0.5 it
# commits to a step (docs/findings/straight-legs.md: val floor speed 0.61x -> 0.80x of the
# dancers', FID_k 194 -> 142, FID_g 101 -> 91).
DANCE_GEN_WEIGHT = 0.5
# "dance": the share of RPS training clips that get the ground-truth beat poses instead of the
# frozen BPS's, so RPS learns to pass through the beat poses it is given (docs/design/training.md, "The dance recipe").
DANCE_GT_BEATS = 0.5
# "dance": RPS's frame encoding counts song frames modulo this period (5 minutes at 10 fps);
# training clips get a random start in [0, period), so no pose can be tied to a window position.
DANCE_POSITION_PERIOD = 3000
# "dance" with genres: the share of training clips whose genre is hidden (the "no genre" slot), so
# that a song without --genre is danced as its music suggests (docs/design/genres.md).
GENRE_DROPOUT = 0.2
# The genre vectors learn at this many times the stage's lr: they start at zero in a model
# fine-tuned from one without genres, and 4 epochs at the stage's lr left them too small to
# matter (docs/design/genres.md).
GENRE_LR_SCALE = 10.0


class StageHyper(NamedTuple):
    """Optimiser settings of one stage, as read by the trainer."""

    epochs: int
    lr: float
    betas: tuple[float, float]
    batch_size: int


@dataclass(frozen=True)
class TrainConfig(_Config):
    """Everything that steers training but not the network shapes (those are ``ModelConfig``).

    ``ablation`` selects the paper's Table 1 ablations: ``"no-bps"`` trains RPS on audio and
    seed beats only, ``"no-rtc"`` drops the RTC term, ``"fixed-ref"`` takes the first segment as
    the RTC reference instead of a random one. ``recipe`` picks the losses and inputs:
    ``"dance"`` (default) adds the motion-statistics term L_ms to BPS and RPS, feeds RPS the
    ground-truth beat poses on half of its training clips and trains RPS without dropout;
    ``"paper"`` is exactly the paper's.
    Epochs, learning rates and batch sizes are the paper's either way.
    """

    bps_epochs: int = 500
    bps_lr: float = 1e-4
    bps_betas: tuple[float, float] = (0.5, 0.99)
    bps_batch_size: int = 8

    rps_epochs: int = 250
    rps_lr: float = 1e-4  # generator
    rps_disc_lr: float = 1e-4
    rps_betas: tuple[float, float] = (0.5, 0.99)
    rps_batch_size: int = 8

    traj_epochs: int = 700
    traj_lr: float = 1e-5
    traj_betas: tuple[float, float] = (0.8, 0.99)
    traj_batch_size: int = 8

    seed: int = 0
    num_workers: int = 0
    log_every: int = 1  # every optimiser step goes to log.jsonl
    ablation: str = "none"
    seed_bank_size: int = 64  # seed windows stored in the model file for `generate`
    recipe: str = "dance"
    genres: bool = False  # BPS, RPS and D take the sequences' genres (dance recipe only)
    genre_film: bool = True  # with genres: RPS also gets the genre before every block (FiLM)

    def __post_init__(self) -> None:
        for name in ("bps_epochs", "rps_epochs", "traj_epochs", "bps_batch_size",
                     "rps_batch_size", "traj_batch_size", "log_every", "seed_bank_size"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value > 0):
                raise ConfigError(f"TrainConfig.{name} must be a positive integer, got {value!r}")
        for name in ("bps_lr", "rps_lr", "rps_disc_lr", "traj_lr"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ConfigError(f"TrainConfig.{name} must be > 0, got {value!r}")
        for name in ("bps_betas", "rps_betas", "traj_betas"):
            value = getattr(self, name)
            if (not isinstance(value, tuple) or len(value) != 2
                    or not all(isinstance(b, (int, float)) and 0 <= b < 1 for b in value)):
                raise ConfigError(
                    f"TrainConfig.{name} must be two numbers in [0, 1), got {value!r}")
        if not (isinstance(self.num_workers, int) and self.num_workers >= 0):
            raise ConfigError(f"TrainConfig.num_workers must be an integer >= 0, got {self.num_workers!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ConfigError(f"TrainConfig.seed must be an integer >= 0, got {self.seed!r}")
        if self.recipe not in RECIPES:
            raise ConfigError(f"TrainConfig.recipe must be one of {list(RECIPES)}, got {self.recipe!r}")
        if not isinstance(self.genres, bool):
            raise ConfigError(f"TrainConfig.genres must be true or false, got {self.genres!r}")
        if not isinstance(self.genre_film, bool):
            raise ConfigError(f"TrainConfig.genre_film must be true or false, got {self.genre_film!r}")
        if self.genres and self.recipe != "dance":
            raise ConfigError("--genres is a deviation of the dance recipe; --recipe paper trains the "
                              "paper's networks, which take no genre")
        if self.ablation not in ABLATIONS:
            raise ConfigError(f"TrainConfig.ablation must be one of {list(ABLATIONS)}, got {self.ablation!r}")

    @property
    def loss_weights(self) -> "LossWeights":
        """The loss weights of the recipe: the paper's; for ``"dance"`` plus L_ms and the GAN
        term at :data:`DANCE_GEN_WEIGHT`."""
        if self.recipe == "dance":
            return LossWeights(ms=DANCE_MS_WEIGHT, gen=DANCE_GEN_WEIGHT)
        return LossWeights()

    @property
    def rps_keeps_last(self) -> bool:
        """Whether RPS's model is its last epoch rather than its best validation: True for
        ``"dance"``, whose validation (the reconstruction and L_ms) does not see what the GAN
        term buys (docs/design/training.md, "The dance recipe")."""
        return self.recipe == "dance"

    @property
    def rps_dropout(self) -> float | None:
        """Dropout of the RPS generator and discriminator while training: 0 for ``"dance"``
        (dropout jitter passes for motion in training mode, docs/findings/paper-recipe-mean-pose.md), None = the model
        config's for ``"paper"``."""
        return 0.0 if self.recipe == "dance" else None

    def recipe_model_config(self, model_config: ModelConfig) -> ModelConfig:
        """The networks the recipe trains: the ``"dance"`` recipe standardises the audio inputs
        (``ModelConfig.feature_norm``), gives RPS song positions
        (``ModelConfig.position_period``) and, with ``genres``, a genre input to BPS, RPS and D
        (``ModelConfig.genres``) and, unless ``genre_film`` is off, RPS's per-block genre FiLM
        (``ModelConfig.genre_film``);
        ``"paper"`` keeps the config as given."""
        if self.recipe != "dance":
            return model_config
        return model_config.replace(feature_norm=True, position_period=DANCE_POSITION_PERIOD,
                                    genres=len(GENRES) if self.genres else 0,
                                    genre_film=self.genres and self.genre_film)

    @property
    def rps_gt_beats(self) -> float:
        """Share of RPS training clips fed ground-truth beat poses (0 for the paper's recipe)."""
        return DANCE_GT_BEATS if self.recipe == "dance" else 0.0

    def stage(self, name: str) -> StageHyper:
        """Optimiser settings of stage ``name`` (``"bps"``, ``"rps"`` or ``"traj"``)."""
        if name not in STAGES:
            raise ConfigError(f"unknown training stage {name!r}; expected one of {list(STAGES)}")
        return StageHyper(
            epochs=getattr(self, f"{name}_epochs"),
            lr=float(getattr(self, f"{name}_lr")),
            betas=tuple(float(b) for b in getattr(self, f"{name}_betas")),  # type: ignore[arg-type]
            batch_size=getattr(self, f"{name}_batch_size"),
        )

    def with_overrides(self, *, epochs: int | None = None, batch_size: int | None = None,
                       lr: float | None = None) -> "TrainConfig":
        """Apply one value to every stage (the CLI's ``--epochs``/``--batch-size``/``--lr``)."""
        changes: dict[str, object] = {}
        for name in STAGES:
            if epochs is not None:
                changes[f"{name}_epochs"] = epochs
            if batch_size is not None:
                changes[f"{name}_batch_size"] = batch_size
            if lr is not None:
                changes[f"{name}_lr"] = lr
        if lr is not None:
            changes["rps_disc_lr"] = lr
        return self.replace(**changes)
