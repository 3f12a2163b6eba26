"""Beat Pose Synthesis (BPS): audio + seed beat poses -> the poses at every beat, in one shot.

Shape legend: b batch, T frames, B beat slots, k = 23 bones, c channels.

1. MFCC / Chroma encoders run over the full-rate audio (b, T, ·) and their outputs are gathered
   at the beat frames: each beat feature then summarises its local temporal context (the
   authors' code never sampled the audio at the beats).
2. The pose encoder encodes the seed beat poses slot by slot; non-seed slots get a learned
   mask token.
3. Θ_B runs over the beat tokens [A_B ; Q_B] (width D_M + D_C + D_P) with a sinusoidal encoding
   of the beat *times* (irregular frame indices). Every block: self-attention over the beat
   tokens, cross-attention to the two modality streams kept apart (audio tokens and seed-pose
   tokens), feed-forward. Padded slots are masked out as keys everywhere.
4. A linear head gives 23 bone vectors per slot, normalised to unit length. Seed slots return
   the given seed poses (they are inputs, not predictions).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from ..skeleton import NUM_BONES
from .encoders import (EPS, Block, audio_encoders, PoseEncoder, add_genre, check_audio, check_beats,
                       check_bones, genre_embedding, key_mask, sinusoidal_encoding)


class BPS(nn.Module):
    """Beat Pose Synthesis network (paper §3.1)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w = cfg.bps_width
        self.mfcc_enc, self.chroma_enc = audio_encoders(cfg, d_chroma=cfg.d_chroma_bps)
        # Beat slots are irregular in time: no temporal convolution across slots.
        self.pose_enc = PoseEncoder(3, cfg.d_pose, hidden=cfg.pose_hidden, part_hidden=cfg.part_hidden,
                                    layers=cfg.pose_layers, temporal_kernel=1)
        self.mask_token = nn.Parameter(torch.randn(cfg.d_pose) * 0.02)
        d_audio = cfg.d_mfcc + cfg.d_chroma_bps
        self.audio_tokens = nn.Linear(d_audio, w)
        self.pose_tokens = nn.Linear(cfg.d_pose, w)
        self.blocks = nn.ModuleList([
            Block(w, cfg.bps_heads, ff_mult=cfg.ff_mult, dropout=cfg.dropout, cross=True)
            for _ in range(cfg.bps_blocks)
        ])
        self.norm = nn.LayerNorm(w)
        self.head = nn.Linear(w, NUM_BONES * 3)
        self.genre = genre_embedding(cfg, w)  # not in the paper: the genre asked for

    def forward(self, *, mfcc: torch.Tensor, chroma: torch.Tensor, beat_frames: torch.Tensor,
                beat_mask: torch.Tensor, seed_beat_mask: torch.Tensor,
                beat_bones: torch.Tensor, genre: torch.Tensor | None = None) -> torch.Tensor:
        """Poses at every beat slot.

        Parameters
        ----------
        mfcc : torch.Tensor [shape=(b, T, mfcc_channels)]
        chroma : torch.Tensor [shape=(b, T, chroma_channels)]
        beat_frames : torch.Tensor [shape=(b, B), int64]
            Frame of each slot in [0, T) (padded slots: any value, conventionally 0).
        beat_mask : torch.Tensor [shape=(b, B), bool]
            True for real beats.
        seed_beat_mask : torch.Tensor [shape=(b, B), bool]
            True for the seed beats (inputs).
        beat_bones : torch.Tensor [shape=(b, B, 23, 3)]
            Bones at the beat frames; only the seed slots are read.
        genre : torch.Tensor [shape=(b,), int64], optional
            ``danceanyway.genres`` indices (None: no genre asked); read when ``cfg.genres`` > 0.

        Returns
        -------
        torch.Tensor [shape=(b, B, 23, 3)]
            Unit bone vectors; seed slots hold the (normalised) given seed poses.
        """
        cfg = self.cfg
        b, t = check_audio(mfcc, chroma, mfcc_channels=cfg.mfcc_channels,
                           chroma_channels=cfg.chroma_channels, max_frames=cfg.max_frames)
        check_beats(beat_frames, beat_mask, batch=b, frames=t)
        n_slots = beat_frames.shape[1]
        check_bones("beat_bones", beat_bones, batch=b, frames=n_slots)
        if seed_beat_mask.shape != beat_mask.shape or seed_beat_mask.dtype != torch.bool:
            raise ValueError(f"seed_beat_mask: expected a {tuple(beat_mask.shape)} bool tensor, got "
                             f"{tuple(seed_beat_mask.shape)} {seed_beat_mask.dtype}")
        seed = seed_beat_mask & beat_mask
        # 1. audio at full rate, gathered at the beats
        frames = beat_frames.clamp(0, t - 1)
        audio = torch.cat([self.mfcc_enc(mfcc), self.chroma_enc(chroma)], dim=-1)
        audio = torch.gather(audio, 1, frames[..., None].expand(-1, -1, audio.shape[-1]))
        # 2. seed poses; zeroing the unread slots keeps them out of the graph entirely
        given = F.normalize(beat_bones, dim=-1, eps=EPS) * seed[..., None, None]
        pose = self.pose_enc(given)
        pose = torch.where(seed[..., None], pose, self.mask_token.to(pose.dtype))
        # 3. Θ_B over beat tokens, cross-attending to the audio and seed-pose streams
        pe = sinusoidal_encoding(frames, cfg.bps_width).to(audio.dtype)
        x = add_genre(torch.cat([audio, pose], dim=-1) + pe, self.genre, genre)
        memory = torch.cat([self.audio_tokens(audio) + pe, self.pose_tokens(pose) + pe], dim=1)
        self_mask = key_mask(beat_mask)
        cross_mask = key_mask(torch.cat([beat_mask, seed], dim=1))
        for block in self.blocks:
            x = block(x, memory, self_mask=self_mask, cross_mask=cross_mask)
        # 4. unit bones; seed slots are the inputs themselves
        out = self.head(self.norm(x)).view(b, n_slots, NUM_BONES, 3)
        out = F.normalize(out, dim=-1, eps=EPS)
        return torch.where(seed[..., None, None], given, out)
