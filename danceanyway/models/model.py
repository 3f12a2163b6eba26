"""The container of all four networks, its model-file payload, parameter counts and FLOPs."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

from ..config import NO_ABLATION, NO_BPS, Ablation, AudioConfig, ClipConfig, ModelConfig
from ..errors import CheckpointError
from ..skeleton import NUM_BONES
from .bps import BPS
from .rps import Discriminator, RPSGenerator
from .trajectory import TrajectoryPredictor

#: The four networks, in the order of the pipeline; each name is the network's attribute of
#: DanceAnyWayModel, its stage's net name in training checkpoints, and its row in summaries.
NETWORKS: tuple[str, ...] = ("bps", "rps", "disc", "traj")


class DanceAnyWayModel(nn.Module):
    """``.bps`` (BPS), ``.rps`` (RPSGenerator), ``.disc`` (Discriminator), ``.traj`` (TrajectoryPredictor)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        if not isinstance(cfg, ModelConfig):
            raise TypeError(f"DanceAnyWayModel: cfg must be a ModelConfig, got {type(cfg).__name__}")
        self.cfg = cfg
        self.bps = BPS(cfg)
        self.rps = RPSGenerator(cfg)
        self.disc = Discriminator(cfg)
        self.traj = TrajectoryPredictor(cfg)

    def model_payload(self, *, audio_config: AudioConfig | None = None,
                      clip_config: ClipConfig | None = None, stages: tuple[str, ...] | list[str] = (),
                      seed_bank: dict[str, torch.Tensor] | None = None) -> dict[str, Any]:
        """A model-file dict (docs/design/contracts.md, "Model file"); pass it to ``save_checkpoint``.

        ``clip_config`` defaults to the clip geometry of the model config; tensors are copied
        to the CPU so the file loads anywhere.
        """
        cfg = self.cfg
        if clip_config is None:
            clip_config = cfg.clip_config()
        payload: dict[str, Any] = {
            "kind": "model",
            "model_config": cfg.to_dict(),
            "audio_config": (audio_config or AudioConfig()).to_dict(),
            "clip_config": clip_config.to_dict(),
            "state_dict": {k: v.detach().cpu().clone() for k, v in self.state_dict().items()},
            "stages": list(stages),
        }
        if seed_bank is not None:
            payload["seed_bank"] = {k: torch.as_tensor(v).detach().cpu() for k, v in seed_bank.items()}
        return payload

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> "DanceAnyWayModel":
        """Rebuild a model from a :meth:`model_payload` dict (e.g. a loaded model file).

        Raises :class:`CheckpointError` if the dict lacks ``model_config`` / ``state_dict`` or the
        weights do not fit the config; ``ConfigError`` for an invalid config.
        """
        if not isinstance(payload, dict):
            raise CheckpointError(f"model payload: expected a dict, got {type(payload).__name__}")
        missing = [k for k in ("model_config", "state_dict") if k not in payload]
        if missing:
            raise CheckpointError(f"model payload: lacks {missing}")
        model = cls(ModelConfig.from_dict(dict(payload["model_config"])))
        try:
            model.load_state_dict(payload["state_dict"])
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()
            reason = " ".join(line.strip() for line in first[:3])
            raise CheckpointError(f"model payload: weights do not match model_config ({reason[:300]})") from None
        return model


    def window_step(self, *, mfcc: torch.Tensor, chroma: torch.Tensor, beat_frames: torch.Tensor,
                    beat_mask: torch.Tensor, seed_beat_mask: torch.Tensor, seed_bones: torch.Tensor,
                    seed_beat_bones: torch.Tensor, ablation: Ablation = NO_ABLATION,
                    noise: torch.Tensor | None = None, generator: torch.Generator | None = None,
                    frame_offset: torch.Tensor | None = None,
                    genre: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """One window of the paper's pipeline: BPS gives the beat poses, RPS every pose.

        Shapes: b windows, T frames, B beat slots, s seed frames, k = 23 bones.

        Parameters
        ----------
        mfcc, chroma : torch.Tensor [shape=(b, T, c)]
        beat_frames, beat_mask, seed_beat_mask : torch.Tensor [shape=(b, B)]
        seed_bones : torch.Tensor [shape=(b, s, k, 3)] the window's seed motion.
        seed_beat_bones : torch.Tensor [shape=(b, B, k, 3)] the seed's poses at its beat slots
            (anything elsewhere).
        ablation : Ablation
            How the model was trained; ``NO_BPS`` skips BPS as that model's RPS was trained.
        noise : torch.Tensor [shape=(b, T, rps_noise_dim)], optional
            RPS's ε; drawn from ``generator`` when None.
        frame_offset : torch.Tensor [shape=(b,)], optional
            The window's first song frame (RPS's frame encoding, ``ModelConfig.position_period``).
        genre : torch.Tensor [shape=(b,), int64], optional
            The genre asked for (``danceanyway.genres`` indices; None: none), for a model with
            ``ModelConfig.genres`` > 0.

        Returns
        -------
        (torch.Tensor [shape=(b, T, k, 3)], torch.Tensor [shape=(b, B, k, 3)])
            RPS's poses of every frame and the beat poses it was given.
        """
        bps = None if ablation == NO_BPS else self.bps
        beats, mask = beat_poses(bps, mfcc=mfcc, chroma=chroma, beat_frames=beat_frames,
                                 beat_mask=beat_mask, seed_beat_mask=seed_beat_mask,
                                 beat_bones=seed_beat_bones, genre=genre)
        out, _ = self.rps(mfcc=mfcc, chroma=chroma, beat_frames=beat_frames, beat_mask=mask,
                          seed_bones=seed_bones, beat_bones=beats, noise=noise, generator=generator,
                          frame_offset=frame_offset, genre=genre)
        return out, beats


def beat_poses(bps: nn.Module | None, *, mfcc: torch.Tensor, chroma: torch.Tensor,
               beat_frames: torch.Tensor, beat_mask: torch.Tensor, seed_beat_mask: torch.Tensor,
               beat_bones: torch.Tensor, genre: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The beat poses RPS is given, and the beat mask it sees (the BPS half of a window step).

    Seed slots keep the real seed poses ``beat_bones``; BPS predicts only the others. Without a
    BPS (the paper's "-BPS" ablation) RPS sees the seed beats only: the other slots are zero and
    masked out.

    Returns
    -------
    (torch.Tensor [shape=(b, B, k, 3)], torch.Tensor [shape=(b, B)] bool)
    """
    keep = seed_beat_mask[:, :, None, None]
    if bps is None:
        return beat_bones * keep, beat_mask & seed_beat_mask
    pred = bps(mfcc=mfcc, chroma=chroma, beat_frames=beat_frames, beat_mask=beat_mask,
               seed_beat_mask=seed_beat_mask, beat_bones=beat_bones, genre=genre)
    return torch.where(keep, beat_bones, pred.float()), beat_mask


# ---------------------------------------------------------------------------------------------
# sizes


def build_networks(cfg: ModelConfig) -> dict[str, nn.Module]:
    """The four networks of :data:`NETWORKS`, freshly initialised."""
    return {"bps": BPS(cfg), "rps": RPSGenerator(cfg), "disc": Discriminator(cfg), "traj": TrajectoryPredictor(cfg)}


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def model_summary(cfg: ModelConfig) -> dict[str, int]:
    """Parameter counts ``{"bps", "rps", "disc", "traj"}``."""
    return {name: count_parameters(net) for name, net in build_networks(cfg).items()}


def example_inputs(cfg: ModelConfig, *, batch: int = 1, frames: int | None = None,
                   generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """A random batch in the "Batch dict" layout (beats every 5 frames), for tests and benchmarks.

    Returns ``mfcc (b,T,60)``, ``chroma (b,T,12)``, ``bones (b,T,23,3)`` unit, ``root (b,T,3)``,
    ``beat_frames (b,B)``, ``beat_mask (b,B)``, ``seed_beat_mask (b,B)``, ``beat_bones (b,B,23,3)``.
    """
    t = cfg.clip_frames if frames is None else frames
    n_seed = min(cfg.seed_frames, t - 1)
    g = generator
    bones = torch.randn(batch, t, NUM_BONES, 3, generator=g)
    bones = bones / bones.norm(dim=-1, keepdim=True)
    slots = cfg.max_beats
    grid = torch.arange(2, t, 5)
    seed_beats = grid[grid < n_seed][-cfg.seed_beats:]
    rest = grid[grid >= n_seed][: slots - cfg.seed_beats]
    frames_1 = torch.zeros(slots, dtype=torch.int64)
    mask_1 = torch.zeros(slots, dtype=torch.bool)
    frames_1[: len(seed_beats)] = seed_beats
    mask_1[: len(seed_beats)] = True
    frames_1[cfg.seed_beats: cfg.seed_beats + len(rest)] = rest
    mask_1[cfg.seed_beats: cfg.seed_beats + len(rest)] = True
    seed_mask_1 = torch.zeros(slots, dtype=torch.bool)
    seed_mask_1[: len(seed_beats)] = True
    beat_frames = frames_1.expand(batch, -1).clone()
    beat_bones = torch.gather(bones, 1, beat_frames[:, :, None, None].expand(-1, -1, NUM_BONES, 3))
    return {
        "mfcc": torch.randn(batch, t, cfg.mfcc_channels, generator=g),
        "chroma": torch.rand(batch, t, cfg.chroma_channels, generator=g),
        "bones": bones,
        "root": torch.randn(batch, t, 3, generator=g) * 0.1,
        "beat_frames": beat_frames,
        "beat_mask": mask_1.expand(batch, -1).clone(),
        "seed_beat_mask": seed_mask_1.expand(batch, -1).clone(),
        "beat_bones": beat_bones,
    }


def network_call(name: str, net: nn.Module, x: dict[str, torch.Tensor], *,
                 seed_frames: int) -> Any:
    """Run network ``name`` of :data:`NETWORKS` on an :func:`example_inputs` batch (inference path)."""
    if name == "bps":
        return net(mfcc=x["mfcc"], chroma=x["chroma"], beat_frames=x["beat_frames"],
                   beat_mask=x["beat_mask"], seed_beat_mask=x["seed_beat_mask"], beat_bones=x["beat_bones"])
    if name == "rps":
        return net(mfcc=x["mfcc"], chroma=x["chroma"], seed_bones=x["bones"][:, :seed_frames],
                   beat_bones=x["beat_bones"], beat_frames=x["beat_frames"], beat_mask=x["beat_mask"],
                   noise=torch.zeros(x["mfcc"].shape[0], x["mfcc"].shape[1], net.cfg.rps_noise_dim))
    if name == "disc":
        return net(x["bones"])
    if name == "traj":
        return net.generate(bones=x["bones"], seed_root=x["root"][:, :seed_frames])
    raise ValueError(f"unknown network {name!r}; expected one of {list(NETWORKS)}")


def _gru_flops(gru: nn.GRU, batch: int, frames: int) -> int:
    # FlopCounterMode has no formula for the fused RNN kernels: count the gate matmuls
    # (3 gates, input and hidden projections, 2 FLOPs per multiply-add, both directions).
    h, i = gru.hidden_size, gru.input_size
    directions = 2 if gru.bidirectional else 1
    return 2 * 3 * (i * h + h * h) * frames * batch * directions * gru.num_layers


def forward_flops(cfg: ModelConfig, *, batch: int = 1, frames: int | None = None) -> dict[str, int]:
    """Forward FLOPs per network for a batch of clips (``frames`` default ``cfg.clip_frames``).

    Counted with ``torch.utils.flop_counter.FlopCounterMode`` (matmuls, convolutions, attention),
    plus an analytic count for the discriminator's GRU. The trajectory predictor counts its
    autoregressive ``generate``.
    """

    x = example_inputs(cfg, batch=batch, frames=frames, generator=torch.Generator().manual_seed(0))
    seed_frames = min(cfg.seed_frames, x["mfcc"].shape[1] - 1)
    out: dict[str, int] = {}
    for name, net in build_networks(cfg).items():
        net.eval()
        counter = FlopCounterMode(display=False)
        with torch.no_grad(), counter:
            network_call(name, net, x, seed_frames=seed_frames)
        flops = counter.get_total_flops()
        if isinstance(net, Discriminator):
            flops += _gru_flops(net.gru, batch, x["mfcc"].shape[1])
        out[name] = int(flops)
    return out
