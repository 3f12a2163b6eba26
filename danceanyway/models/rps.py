"""Repletion Pose Synthesis (RPS): generator (TE Θ_R -> TD Φ_Z -> TD Φ_U) and discriminator.

Shape legend: b batch, T frames, T_S seed frames, B beat slots, k = 23 bones, c channels.

Generator
1. MFCC / Chroma encoders over all T frames.
2. Pose input per frame: the seed bones for t < T_S, the beat bones scattered to their beat
   frames (valid slots at t >= T_S; inside the seed the real seed wins), zeros elsewhere, plus a
   per-bone "missing" channel (1 where no pose is known) -> pose encoder (4 channels in).
3. Noise ε (b, T, noise_dim) is concatenated; Θ_R (self-attention, sinusoidal frame encoding)
   gives E_R.
4. Φ_Z: a transformer decoder whose target stream is a projection of E_R to D_Z (plus the frame
   encoding), self-attending and cross-attending to E_R -> Z_R (the RTC loss space).
5. Φ_U: a transformer decoder on Z_R, cross-attending to E_R -> 23 bone vectors per frame,
   normalised to unit length.
The ablation "-BPS" is a call with ``beat_mask`` all False: only the seed is known.

Not in the paper, with a genre input (``cfg.genres`` > 0): a genre vector is added at the
inputs of Θ_R and Φ_Z, and with ``cfg.genre_film`` the stream is also scaled and shifted per
genre before every block of Θ_R, Φ_Z and Φ_U (FiLM; docs/design/genres.md).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from ..skeleton import NUM_BONES
from .encoders import (EPS, Block, audio_encoders, PoseEncoder, add_genre, check_audio, check_beats,
                       check_bones, film, frame_positions, genre_embedding, genre_films, sinusoidal_encoding)


def scatter_beat_poses(*, seed_bones: torch.Tensor, beat_bones: torch.Tensor, beat_frames: torch.Tensor,
                       beat_mask: torch.Tensor, frames: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Known poses on the frame grid.

    Parameters
    ----------
    seed_bones : torch.Tensor [shape=(b, T_S, 23, 3)]
    beat_bones : torch.Tensor [shape=(b, B, 23, 3)]
    beat_frames : torch.Tensor [shape=(b, B), int64]
    beat_mask : torch.Tensor [shape=(b, B), bool]
    frames : int
        T.

    Returns
    -------
    poses : torch.Tensor [shape=(b, T, 23, 3)]
        Seed for t < T_S, beat poses at valid beat frames >= T_S, zeros elsewhere.
    known : torch.Tensor [shape=(b, T), bool]
    """
    b, n_seed = seed_bones.shape[:2]
    use = beat_mask & (beat_frames >= n_seed)
    # Unused slots are sent to a spare row T that is dropped afterwards.
    idx = torch.where(use, beat_frames, torch.full_like(beat_frames, frames))
    rows = torch.arange(b, device=idx.device)[:, None].expand_as(idx)
    grid = beat_bones.new_zeros(b, frames + 1, NUM_BONES, 3).index_put((rows, idx), beat_bones)
    known = torch.zeros(b, frames + 1, dtype=torch.bool, device=idx.device).index_put(
        (rows, idx), torch.ones_like(use))
    poses = torch.cat([seed_bones, grid[:, n_seed:frames]], dim=1)
    known = torch.cat([torch.ones(b, n_seed, dtype=torch.bool, device=idx.device),
                       known[:, n_seed:frames]], dim=1)
    return poses, known


class RPSGenerator(nn.Module):
    """RPS generator (paper §3.2, "Generator")."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w, dz = cfg.rps_width, cfg.d_z
        self.mfcc_enc, self.chroma_enc = audio_encoders(cfg, d_chroma=cfg.d_chroma_rps)
        self.pose_enc = PoseEncoder(4, cfg.d_pose, hidden=cfg.pose_hidden, part_hidden=cfg.part_hidden,
                                    layers=cfg.pose_layers, temporal_kernel=cfg.pose_temporal_kernel)
        self.encoder = nn.ModuleList([
            Block(w, cfg.rps_heads, ff_mult=cfg.ff_mult, dropout=cfg.dropout) for _ in range(cfg.rps_blocks)
        ])
        self.enc_norm = nn.LayerNorm(w)
        self.z_in = nn.Linear(w, dz)
        self.z_dec = nn.ModuleList([
            Block(dz, cfg.z_heads, ff_mult=cfg.ff_mult, dropout=cfg.dropout, cross=True, context_dim=w)
            for _ in range(cfg.z_blocks)
        ])
        self.z_norm = nn.LayerNorm(dz)
        self.u_dec = nn.ModuleList([
            Block(dz, cfg.u_heads, ff_mult=cfg.ff_mult, dropout=cfg.dropout, cross=True, context_dim=w)
            for _ in range(cfg.u_blocks)
        ])
        self.u_norm = nn.LayerNorm(dz)
        self.head = nn.Linear(dz, NUM_BONES * 3)
        # not in the paper: the genre asked for, at the input of Θ_R and of Φ_Z
        self.genre_enc = genre_embedding(cfg, w)
        self.genre_z = genre_embedding(cfg, dz)
        # ... and with cfg.genre_film, a FiLM of the stream before every block of Θ_R, Φ_Z, Φ_U
        self.genre_film_enc = genre_films(cfg, w, cfg.rps_blocks)
        self.genre_film_z = genre_films(cfg, dz, cfg.z_blocks)
        self.genre_film_u = genre_films(cfg, dz, cfg.u_blocks)

    def forward(self, *, mfcc: torch.Tensor, chroma: torch.Tensor, seed_bones: torch.Tensor,
                beat_bones: torch.Tensor, beat_frames: torch.Tensor, beat_mask: torch.Tensor,
                noise: torch.Tensor | None = None, generator: torch.Generator | None = None,
                frame_offset: torch.Tensor | None = None,
                genre: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Poses at all T frames and the latent sequence Z_R.

        Parameters
        ----------
        mfcc : torch.Tensor [shape=(b, T, mfcc_channels)]
        chroma : torch.Tensor [shape=(b, T, chroma_channels)]
        seed_bones : torch.Tensor [shape=(b, T_S, 23, 3)], T_S < T
        beat_bones : torch.Tensor [shape=(b, B, 23, 3)]
            Beat poses (BPS output, or ground truth); read only where ``beat_mask``.
        beat_frames : torch.Tensor [shape=(b, B), int64]
        beat_mask : torch.Tensor [shape=(b, B), bool]
        noise : torch.Tensor [shape=(b, T, rps_noise_dim)], optional
            ε_RE; drawn from ``generator`` (standard normal) when None.
        generator : torch.Generator, optional
            On the inputs' device.
        frame_offset : torch.Tensor [shape=(b,), int64], optional
            Where the window starts in the song, in frames; the frame encoding counts
            ``(frame_offset + t) % position_period`` when ``cfg.position_period`` > 0 and is
            the window's own 0..T-1 otherwise (or when None).
        genre : torch.Tensor [shape=(b,), int64], optional
            ``danceanyway.genres`` indices (None: no genre asked); read when ``cfg.genres`` > 0.

        Returns
        -------
        bones : torch.Tensor [shape=(b, T, 23, 3)]
            Unit bone vectors.
        z : torch.Tensor [shape=(b, T, d_z)]
        """
        cfg = self.cfg
        b, t = check_audio(mfcc, chroma, mfcc_channels=cfg.mfcc_channels,
                           chroma_channels=cfg.chroma_channels, max_frames=cfg.max_frames)
        check_bones("seed_bones", seed_bones, batch=b)
        if not 0 < seed_bones.shape[1] < t:
            raise ValueError(f"seed_bones: {seed_bones.shape[1]} frames, expected 1..{t - 1} "
                                    f"(fewer than the {t} audio frames)")
        check_beats(beat_frames, beat_mask, batch=b, frames=t)
        check_bones("beat_bones", beat_bones, batch=b, frames=beat_frames.shape[1])
        if noise is None:
            noise = torch.randn((b, t, cfg.rps_noise_dim), generator=generator, device=mfcc.device,
                                dtype=mfcc.dtype)
        elif noise.shape != (b, t, cfg.rps_noise_dim):
            raise ValueError(f"noise: expected shape {(b, t, cfg.rps_noise_dim)}, got {tuple(noise.shape)}")
        # 1-2. features
        seed = F.normalize(seed_bones, dim=-1, eps=EPS)
        beats = F.normalize(beat_bones, dim=-1, eps=EPS)
        poses, known = scatter_beat_poses(seed_bones=seed, beat_bones=beats, beat_frames=beat_frames,
                                          beat_mask=beat_mask, frames=t)
        missing = (~known).to(poses.dtype)[..., None, None].expand(b, t, NUM_BONES, 1)
        pose = self.pose_enc(torch.cat([poses, missing], dim=-1))
        pe_pos = frame_positions(b, t, mfcc.device)
        if cfg.position_period > 0 and frame_offset is not None:
            pe_pos = (pe_pos + frame_offset.to(pe_pos.device)[:, None]) % cfg.position_period
        # 3. Θ_R
        x = torch.cat([self.mfcc_enc(mfcc), self.chroma_enc(chroma), pose, noise.to(pose.dtype)], dim=-1)
        x = add_genre(x + sinusoidal_encoding(pe_pos, cfg.rps_width).to(x.dtype), self.genre_enc, genre)
        for i, block in enumerate(self.encoder):
            x = block(film(self.genre_film_enc, i, x, genre))
        e = self.enc_norm(x)
        # 4. Φ_Z
        z = add_genre(self.z_in(e) + sinusoidal_encoding(pe_pos, cfg.d_z).to(e.dtype), self.genre_z, genre)
        for i, block in enumerate(self.z_dec):
            z = block(film(self.genre_film_z, i, z, genre), e)
        z = self.z_norm(z)
        # 5. Φ_U
        u = z
        for i, block in enumerate(self.u_dec):
            u = block(film(self.genre_film_u, i, u, genre), e)
        bones = self.head(self.u_norm(u)).view(b, t, NUM_BONES, 3)
        return F.normalize(bones, dim=-1, eps=EPS), z


class Discriminator(nn.Module):
    """RPS discriminator: pose encoder -> BiGRU (H_D) -> FC -> one logit per sequence.

    The per-frame logits of the BiGRU outputs are averaged over time, so every frame's
    realism counts equally and the logit does not depend on the sequence length. Returns
    logits; the losses apply the sigmoid (BCE with logits). With a genre input
    (``cfg.genres`` > 0, not in the paper) a projection term ``<h_t, e_genre>`` is added to every
    frame's logit: the discriminator judges "a real dance of this genre".
    """

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.pose_enc = PoseEncoder(3, cfg.d_pose, hidden=cfg.pose_hidden, part_hidden=cfg.part_hidden,
                                    layers=cfg.pose_layers, temporal_kernel=cfg.pose_temporal_kernel)
        self.gru = nn.GRU(cfg.d_pose, cfg.disc_hidden, batch_first=True, bidirectional=True)
        self.fc = nn.Sequential(nn.Linear(2 * cfg.disc_hidden, cfg.disc_fc), nn.LeakyReLU(0.2),
                                nn.Linear(cfg.disc_fc, 1))
        self.genre = genre_embedding(cfg, 2 * cfg.disc_hidden)

    def forward(self, bones: torch.Tensor, genre: torch.Tensor | None = None) -> torch.Tensor:
        """``bones`` (b, t, 23, 3) and ``genre`` (b,) int64 (optional) -> logits (b,)."""
        check_bones("bones", bones)
        h, _ = self.gru(self.pose_enc(bones))
        logits = self.fc(h).squeeze(-1)
        if self.genre is not None:
            logits = logits + (h * self.genre(genre, h.shape[0]).to(h.dtype)).sum(-1)
        return logits.mean(dim=1)
