"""Trajectory predictor: bones -> window-local root trajectory (TE Θ_T -> autoregressive TD Φ_T).

Shape legend: b batch, T frames, T_S seed frames, c channels.

Root values are *window-local* (docs/design/contracts.md, "Models"): the clip's first-frame x and z subtracted, y kept.
Θ_T encodes the pose features of all T frames (non-causal: the whole pose sequence is known);
Φ_T decodes the root causally. Decoder token t carries root_{t-1} (a learned start token at
t = 0) and predicts a *step*: root_t = root_{t-1} + Δ_t, so an untrained or uncertain decoder
stays near the previous position instead of jumping.
"""

from __future__ import annotations

import torch
from torch import nn

from ..config import ModelConfig
from .encoders import Block, PoseEncoder, check_bones, frame_positions, sinusoidal_encoding


class TrajectoryPredictor(nn.Module):
    """Root trajectory from bones (paper §3.2, "Trajectory Predictor")."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w = cfg.traj_width
        self.pose_enc = PoseEncoder(3, cfg.d_pose, hidden=cfg.pose_hidden, part_hidden=cfg.part_hidden,
                                    layers=cfg.pose_layers, temporal_kernel=cfg.pose_temporal_kernel)
        self.pose_in = nn.Linear(cfg.d_pose, w)
        self.encoder = nn.ModuleList([
            Block(w, cfg.traj_enc_heads, ff_mult=cfg.ff_mult, dropout=cfg.dropout)
            for _ in range(cfg.traj_enc_blocks)
        ])
        self.enc_norm = nn.LayerNorm(w)
        self.start = nn.Parameter(torch.randn(w) * 0.02)
        self.root_in = nn.Linear(3, w)
        self.decoder = nn.ModuleList([
            Block(w, cfg.traj_dec_heads, ff_mult=cfg.ff_mult, dropout=cfg.dropout, cross=True)
            for _ in range(cfg.traj_dec_blocks)
        ])
        self.dec_norm = nn.LayerNorm(w)
        self.head = nn.Linear(w, 3)

    # -- pieces ----------------------------------------------------------------------------

    def encode(self, bones: torch.Tensor) -> torch.Tensor:
        """Θ_T: (b, T, 23, 3) -> memory (b, T, traj_width)."""
        b, t = bones.shape[:2]
        if t > self.cfg.max_frames:
            raise ValueError(f"bones: {t} frames; the model accepts at most {self.cfg.max_frames} "
                                    f"(ModelConfig.max_frames)")
        x = self.pose_in(self.pose_enc(bones))
        x = x + sinusoidal_encoding(frame_positions(b, t, bones.device), self.cfg.traj_width).to(x.dtype)
        for block in self.encoder:
            x = block(x)
        return self.enc_norm(x)

    def _tokens(self, prev_root: torch.Tensor, pe: torch.Tensor, *, with_start: bool) -> torch.Tensor:
        """Decoder tokens from previous roots (b, n, 3) and their position codes ``pe`` (n', w)."""
        b = prev_root.shape[0]
        tok = self.root_in(prev_root)
        if with_start:
            tok = torch.cat([self.start.to(tok.dtype).expand(b, 1, -1), tok], dim=1)
        return tok + pe.to(tok.dtype)

    def _decode(self, tok: torch.Tensor, memory: torch.Tensor, *, causal: bool,
                caches: list[dict] | None = None) -> torch.Tensor:
        n = tok.shape[1]
        mask = None
        if causal and n > 1:
            mask = torch.ones(n, n, dtype=torch.bool, device=tok.device).tril()
        h = tok
        for i, block in enumerate(self.decoder):
            h = block(h, memory, self_mask=mask, cache=None if caches is None else caches[i])
        return self.head(self.dec_norm(h))

    # -- public ----------------------------------------------------------------------------

    def forward(self, *, bones: torch.Tensor, root: torch.Tensor) -> torch.Tensor:
        """Teacher-forced prediction.

        Parameters
        ----------
        bones : torch.Tensor [shape=(b, T, 23, 3)]
        root : torch.Tensor [shape=(b, T, 3)]
            Window-local ground-truth root; frame t's prediction sees ``root[:, :t]`` only.

        Returns
        -------
        torch.Tensor [shape=(b, T, 3)]
        """
        check_bones("bones", bones)
        b, t = bones.shape[:2]
        if root.shape != (b, t, 3):
            raise ValueError(f"root: expected shape {(b, t, 3)} to match bones, got {tuple(root.shape)}")
        memory = self.encode(bones)
        prev = root[:, :-1]
        pe = sinusoidal_encoding(torch.arange(t, device=bones.device), self.cfg.traj_width)
        delta = self._decode(self._tokens(prev, pe, with_start=True), memory, causal=True)
        base = torch.cat([torch.zeros_like(root[:, :1]), prev], dim=1)
        return base + delta

    @torch.no_grad()
    def generate(self, *, bones: torch.Tensor, seed_root: torch.Tensor) -> torch.Tensor:
        """Autoregressive decoding from a seed, batched, with a key/value cache.

        Parameters
        ----------
        bones : torch.Tensor [shape=(b, T, 23, 3)]
        seed_root : torch.Tensor [shape=(b, T_S, 3)], 1 <= T_S <= T
            Window-local root of the seed frames; copied to the output.

        Returns
        -------
        torch.Tensor [shape=(b, T, 3)]
        """
        check_bones("bones", bones)
        b, t = bones.shape[:2]
        if seed_root.ndim != 3 or seed_root.shape[0] != b or seed_root.shape[2] != 3 \
                or not 0 < seed_root.shape[1] <= t:
            raise ValueError(f"seed_root: expected shape ({b}, T_S, 3) with 1 <= T_S <= {t}, "
                                    f"got {tuple(seed_root.shape)}")
        n_seed = seed_root.shape[1]
        seed_root = seed_root.to(bones.dtype)
        if n_seed == t:
            return seed_root.clone()
        memory = self.encode(bones)
        caches: list[dict] = [{"capacity": t + 1} for _ in self.decoder]
        pe = sinusoidal_encoding(torch.arange(t, device=bones.device), self.cfg.traj_width)
        # Prefill: start token + every seed root, one causal pass; the last output is frame T_S.
        delta = self._decode(self._tokens(seed_root, pe[: n_seed + 1], with_start=True), memory, causal=True,
                             caches=caches)[:, -1:]
        prev = seed_root[:, -1:] + delta
        out = [seed_root, prev]
        for step in range(n_seed + 1, t):
            # One query token per step; it may attend to every cached key, so no mask is needed.
            delta = self._decode(self._tokens(prev, pe[step:step + 1], with_start=False), memory, causal=False,
                                 caches=caches)
            prev = prev + delta
            out.append(prev)
        return torch.cat(out, dim=1)
