"""Feature encoders and the transformer blocks every network is built from.

Shape legend: b batch, t frames (or beat slots), k = 23 bones, p = 6 body parts, c channels.

- :class:`AudioConvEncoder` — the MFCC and Chroma encoders M and C: 1-D convolutions over time.
- :class:`PoseEncoder` — the S2AG-style spatial-temporal graph encoder P: graph convolutions on
  the 23-bone graph, pooling into body parts, graph convolutions on the part graph, D_P per frame.
- :class:`Block` — pre-norm transformer block (self-attention, optional cross-attention,
  feed-forward) with boolean masks and an optional key/value cache for step-by-step decoding.
- :func:`sinusoidal_encoding` — positional encoding of (possibly irregular) frame indices.
- :class:`GenreEmbedding` — a learned vector per genre (and for "no genre"), added to tokens.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from ..skeleton import BODY_PARTS, NUM_BONES, PARENTS

EPS = 1e-8


# ---------------------------------------------------------------------------------------------
# graphs


def bone_adjacency() -> np.ndarray:
    """(23, 23) bool: bones are adjacent when they share a joint (diagonal False)."""
    ends = [{PARENTS[k + 1], k + 1} for k in range(NUM_BONES)]
    adj = np.array([[bool(ends[i] & ends[j]) for j in range(NUM_BONES)] for i in range(NUM_BONES)])
    np.fill_diagonal(adj, False)
    return adj


def part_adjacency() -> np.ndarray:
    """(p, p) bool over ``skeleton.BODY_PARTS``: parts adjacent when any of their bones are."""
    bones = bone_adjacency()
    parts = list(BODY_PARTS.values())
    adj = np.array([[bool(bones[np.ix_(a, b)].any()) for b in parts] for a in parts])
    np.fill_diagonal(adj, False)
    return adj


def normalized_adjacency(adj: np.ndarray) -> torch.Tensor:
    """D^-1/2 (A + I) D^-1/2 of a bool adjacency, as float32 (the GCN propagation matrix)."""
    a = adj.astype(np.float64) + np.eye(len(adj))
    d = 1.0 / np.sqrt(a.sum(1))
    return torch.tensor(d[:, None] * a * d[None, :], dtype=torch.float32)


# ---------------------------------------------------------------------------------------------
# encoders


class AudioConvEncoder(nn.Module):
    """1-D convolutions over time: (b, t, c_in) -> (b, t, c_out).

    'Same' zero padding keeps one output per input frame, so features can be gathered at any
    frame (BPS gathers them at the beats). With ``standardize`` the input is first standardised
    per channel with the fixed buffers ``mean`` and ``std`` (the training set's, set by the
    trainer with :meth:`set_stats` and saved in the model file).
    """

    def __init__(self, in_channels: int, out_channels: int, *, kernel: int, layers: int,
                 standardize: bool = False) -> None:
        super().__init__()
        self.standardize = standardize
        if standardize:
            self.register_buffer("mean", torch.zeros(in_channels))
            self.register_buffer("std", torch.ones(in_channels))
        mods: list[nn.Module] = []
        c = in_channels
        for i in range(layers):
            mods.append(nn.Conv1d(c, out_channels, kernel, padding=kernel // 2))
            if i < layers - 1:
                mods.append(nn.LeakyReLU(0.2))
            c = out_channels
        self.net = nn.Sequential(*mods)
        self.in_channels = in_channels

    def set_stats(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """The per-channel mean and std (c_in,) that standardise the input."""
        if not self.standardize:
            raise ValueError("set_stats: this encoder was built without standardize")
        self.mean.copy_(torch.as_tensor(mean, dtype=self.mean.dtype))
        self.std.copy_(torch.as_tensor(std, dtype=self.std.dtype).clamp_min(1e-3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.standardize:
            x = (x - self.mean.to(x.dtype)) / self.std.to(x.dtype)
        return self.net(x.transpose(1, 2)).transpose(1, 2)


def audio_encoders(cfg: ModelConfig, *, d_chroma: int) -> tuple[AudioConvEncoder, AudioConvEncoder]:
    """The MFCC and chroma encoders of BPS and RPS (they differ in the chroma width only)."""
    mfcc = AudioConvEncoder(cfg.mfcc_channels, cfg.d_mfcc, kernel=cfg.audio_kernel,
                            layers=cfg.audio_layers, standardize=cfg.feature_norm)
    chroma = AudioConvEncoder(cfg.chroma_channels, d_chroma, kernel=cfg.audio_kernel,
                              layers=cfg.audio_layers, standardize=cfg.feature_norm)
    return mfcc, chroma


class GraphConv(nn.Module):
    """One spatial graph convolution (fixed normalised adjacency) + temporal convolution.

    (b, t, n, c_in) -> (b, t, n, c_out). The temporal convolution runs per node over frames
    (kernel 1 = none); a residual projection keeps deep stacks trainable.
    """

    def __init__(self, adj: torch.Tensor, in_channels: int, out_channels: int, *, temporal_kernel: int) -> None:
        super().__init__()
        self.register_buffer("adj", adj, persistent=False)
        self.spatial = nn.Linear(in_channels, out_channels)
        self.temporal = nn.Conv2d(out_channels, out_channels, (temporal_kernel, 1),
                                  padding=(temporal_kernel // 2, 0))
        self.res = nn.Identity() if in_channels == out_channels else nn.Linear(in_channels, out_channels)
        self.act = nn.LeakyReLU(0.2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.act(self.spatial(torch.einsum("ij,btjc->btic", self.adj, x)))
        h = self.temporal(h.permute(0, 3, 1, 2)).permute(0, 2, 3, 1)
        return self.act(h + self.res(x))


class PoseEncoder(nn.Module):
    """S2AG-style pose encoder: bone graph -> body parts -> part graph -> D_P per frame.

    Parameters
    ----------
    in_channels : int
        Channels per bone: 3 (unit vector), 4 when a "missing" indicator is appended (RPS).
    out_channels : int
        D_P.
    hidden, part_hidden : int
        Channels per bone node and per part node.
    layers : int
        Graph convolutions per stage.
    temporal_kernel : int
        Odd kernel over frames; 1 treats every frame independently.

    Forward: ``x`` (b, t, 23, in_channels) -> (b, t, out_channels).
    """

    def __init__(self, in_channels: int, out_channels: int, *, hidden: int, part_hidden: int,
                 layers: int, temporal_kernel: int) -> None:
        super().__init__()
        bones = normalized_adjacency(bone_adjacency())
        parts = normalized_adjacency(part_adjacency())
        self.bone_stage = nn.Sequential(*[
            GraphConv(bones, in_channels if i == 0 else hidden, hidden, temporal_kernel=temporal_kernel)
            for i in range(layers)
        ])
        self.part_stage = nn.Sequential(*[
            GraphConv(parts, hidden if i == 0 else part_hidden, part_hidden, temporal_kernel=temporal_kernel)
            for i in range(layers)
        ])
        # Mean pooling matrix (p, k): part features are the mean of their bones' features.
        pool = torch.zeros(len(BODY_PARTS), NUM_BONES)
        for i, members in enumerate(BODY_PARTS.values()):
            pool[i, list(members)] = 1.0 / len(members)
        self.register_buffer("pool", pool, persistent=False)
        self.out = nn.Linear(len(BODY_PARTS) * part_hidden, out_channels)
        self.in_channels = in_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.bone_stage(x)
        h = torch.einsum("pk,btkc->btpc", self.pool, h)
        h = self.part_stage(h)
        return self.out(h.flatten(2))


# ---------------------------------------------------------------------------------------------
# genre


class GenreEmbedding(nn.Module):
    """One learned ``dim`` vector per genre of ``danceanyway.genres`` plus the "no genre" slot.

    Initialised to zero: a network that gets one starts out as the network without it (a model
    trained without genres is fine-tuned with them unchanged at step 0).
    """

    def __init__(self, genres: int, dim: int) -> None:
        super().__init__()
        self.genres = genres
        self.table = nn.Embedding(genres + 1, dim)
        nn.init.zeros_(self.table.weight)

    def forward(self, genre: torch.Tensor | None, batch: int) -> torch.Tensor:
        """``genre`` (b,) int64 in [0, genres] (None: all "no genre") -> (b, 1, dim)."""
        if genre is None:
            genre = torch.full((batch,), self.genres, dtype=torch.int64, device=self.table.weight.device)
        elif genre.shape != (batch,) or genre.dtype != torch.int64:
            raise ValueError(f"genre: expected a ({batch},) int64 tensor, got {tuple(genre.shape)} {genre.dtype}")
        elif bool(((genre < 0) | (genre > self.genres)).any()):
            raise ValueError(f"genre: indices must lie in [0, {self.genres}], got {genre.tolist()}")
        return self.table(genre.to(self.table.weight.device))[:, None]


def genre_embedding(cfg: ModelConfig, dim: int) -> GenreEmbedding | None:
    """The network's genre input, None for a model without one (``cfg.genres == 0``, the paper's)."""
    return GenreEmbedding(cfg.genres, dim) if cfg.genres > 0 else None


class GenreFilm(nn.Module):
    """A per-genre scale and shift of a stream (FiLM): ``x * (1 + γ_g) + β_g``.

    Zero-initialised like :class:`GenreEmbedding`, so it starts as the identity.
    """

    def __init__(self, genres: int, dim: int) -> None:
        super().__init__()
        self.embedding = GenreEmbedding(genres, 2 * dim)

    def forward(self, x: torch.Tensor, genre: torch.Tensor | None) -> torch.Tensor:
        """``x`` (b, t, dim) and ``genre`` (b,) int64 (None: "no genre") -> (b, t, dim)."""
        gamma, beta = self.embedding(genre, x.shape[0]).to(x.dtype).chunk(2, dim=-1)
        return x * (1 + gamma) + beta


def genre_films(cfg: ModelConfig, dim: int, count: int) -> nn.ModuleList | None:
    """One :class:`GenreFilm` per transformer block of a stack; None without ``cfg.genre_film``."""
    if cfg.genres == 0 or not cfg.genre_film:
        return None
    return nn.ModuleList(GenreFilm(cfg.genres, dim) for _ in range(count))


def film(films: nn.ModuleList | None, index: int, x: torch.Tensor, genre: torch.Tensor | None) -> torch.Tensor:
    """``x`` through the ``index``-th FiLM of ``films``; ``x`` itself when there are none."""
    return x if films is None else films[index](x, genre)


def add_genre(x: torch.Tensor, embedding: GenreEmbedding | None, genre: torch.Tensor | None) -> torch.Tensor:
    """``x`` (b, t, dim) plus the genre's vector; ``x`` itself without a genre input."""
    if embedding is None:
        return x
    return x + embedding(genre, x.shape[0]).to(x.dtype)


# ---------------------------------------------------------------------------------------------
# transformer


def sinusoidal_encoding(positions: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal encoding of frame indices ``positions`` (...,) -> (..., dim).

    Works for irregular positions (beat frames) and any length; the frequencies are those of
    "Attention is all you need" (base 10000).
    """
    half = (dim + 1) // 2
    freq = torch.exp(-math.log(10000.0) * torch.arange(half, device=positions.device,
                                                       dtype=torch.float32) / half)
    angle = positions.to(torch.float32)[..., None] * freq
    enc = torch.stack([angle.sin(), angle.cos()], dim=-1).flatten(-2)
    return enc[..., :dim]


def frame_positions(b: int, t: int, device: torch.device) -> torch.Tensor:
    """(b, t) frame indices 0..t-1."""
    return torch.arange(t, device=device).expand(b, t)


def _lin(m: nn.Linear, x: torch.Tensor) -> torch.Tensor:
    # Functional calls skip nn.Module dispatch: decoding runs ~25 of these per block per step.
    return F.linear(x, m.weight, m.bias)


def _ln(m: nn.LayerNorm, x: torch.Tensor) -> torch.Tensor:
    return F.layer_norm(x, m.normalized_shape, m.weight, m.bias, m.eps)


class Attention(nn.Module):
    """Multi-head attention with a boolean ``mask`` (True = may attend) and optional KV cache."""

    def __init__(self, dim: int, heads: int, *, kv_dim: int | None = None, dropout: float = 0.0) -> None:
        super().__init__()
        kv_dim = dim if kv_dim is None else kv_dim
        self.heads = heads
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(kv_dim, 2 * dim)
        self.o = nn.Linear(dim, dim)
        self.dropout = dropout

    def _split(self, x: torch.Tensor) -> torch.Tensor:
        b, n, c = x.shape
        return x.view(b, n, self.heads, c // self.heads).transpose(1, 2)

    def forward(self, x: torch.Tensor, context: torch.Tensor | None = None, *,
                mask: torch.Tensor | None = None, cache: dict | None = None,
                static_kv: bool = False) -> torch.Tensor:
        """``x`` (b, n, c) queries; ``context`` (b, m, c_kv) keys/values (default ``x``).

        ``mask`` broadcasts to (b, heads, n, m). ``cache``: a dict kept across decoding steps;
        with ``static_kv`` it stores the context's keys/values once (cross-attention), otherwise
        it appends this step's keys/values (causal self-attention).
        """
        q = self._split(_lin(self.q, x))
        if cache is not None and static_kv and "k" in cache:
            k, v = cache["k"], cache["v"]
        else:
            k, v = (self._split(t) for t in _lin(self.kv, x if context is None else context).chunk(2, dim=-1))
            if cache is not None and not static_kv and cache.get("capacity"):
                # Preallocated buffers: appending by torch.cat would copy the whole cache per step.
                if "buf_k" not in cache:
                    shape = (k.shape[0], k.shape[1], int(cache["capacity"]), k.shape[3])
                    cache["buf_k"], cache["buf_v"], cache["len"] = k.new_empty(shape), v.new_empty(shape), 0
                start, end = cache["len"], cache["len"] + k.shape[2]
                cache["buf_k"][:, :, start:end] = k
                cache["buf_v"][:, :, start:end] = v
                cache["len"] = end
                k, v = cache["buf_k"][:, :, :end], cache["buf_v"][:, :, :end]
            elif cache is not None:
                if not static_kv and "k" in cache:
                    k = torch.cat([cache["k"], k], dim=2)
                    v = torch.cat([cache["v"], v], dim=2)
                cache["k"], cache["v"] = k, v
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask,
                                           dropout_p=self.dropout if self.training else 0.0)
        b, h, n, d = y.shape
        return _lin(self.o, y.transpose(1, 2).reshape(b, n, h * d))


def key_mask(valid: torch.Tensor) -> torch.Tensor:
    """(b, m) bool valid keys -> (b, 1, 1, m) attention mask.

    A row with no valid key at all would make softmax produce NaN; such rows attend to every
    key instead (their outputs are never used: every slot of that sample is padding).
    """
    valid = valid | ~valid.any(dim=-1, keepdim=True)
    return valid[:, None, None, :]


class Block(nn.Module):
    """Pre-norm transformer block: self-attention, optional cross-attention, feed-forward."""

    def __init__(self, dim: int, heads: int, *, ff_mult: int, dropout: float,
                 cross: bool = False, context_dim: int | None = None) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = Attention(dim, heads, dropout=dropout)
        self.cross = None
        if cross:
            self.norm2 = nn.LayerNorm(dim)
            self.norm_ctx = nn.LayerNorm(dim if context_dim is None else context_dim)
            self.cross = Attention(dim, heads, kv_dim=context_dim, dropout=dropout)
        self.norm3 = nn.LayerNorm(dim)
        self.ff_in = nn.Linear(dim, ff_mult * dim)
        self.ff_out = nn.Linear(ff_mult * dim, dim)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, context: torch.Tensor | None = None, *,
                self_mask: torch.Tensor | None = None, cross_mask: torch.Tensor | None = None,
                cache: dict | None = None) -> torch.Tensor:
        self_cache = None if cache is None else cache.setdefault("self", {"capacity": cache.get("capacity")})
        x = x + self._drop(self.attn(_ln(self.norm1, x), mask=self_mask, cache=self_cache))
        if self.cross is not None:
            cross_cache = None if cache is None else cache.setdefault("cross", {})
            ctx = None
            if cross_cache is None or "k" not in cross_cache:
                ctx = _ln(self.norm_ctx, context)
            x = x + self._drop(self.cross(_ln(self.norm2, x), ctx, mask=cross_mask, cache=cross_cache,
                                          static_kv=True))
        h = self._drop(F.gelu(_lin(self.ff_in, _ln(self.norm3, x))))
        return x + self._drop(_lin(self.ff_out, h))

    def _drop(self, x: torch.Tensor) -> torch.Tensor:
        # Skipping the module call in eval matters for step-by-step decoding (per-call overhead).
        return self.drop(x) if self.training and self.drop.p > 0 else x


# ---------------------------------------------------------------------------------------------
# input checks shared by the networks


def check_audio(mfcc: torch.Tensor, chroma: torch.Tensor, *, mfcc_channels: int,
                chroma_channels: int, max_frames: int) -> tuple[int, int]:
    """Validate (b, T, mfcc_channels) and (b, T, chroma_channels); return (b, T)."""
    if not torch.is_tensor(mfcc) or mfcc.ndim != 3 or mfcc.shape[-1] != mfcc_channels:
        raise ValueError(f"mfcc: expected a (b, T, {mfcc_channels}) tensor, got "
                         f"{tuple(mfcc.shape) if torch.is_tensor(mfcc) else type(mfcc).__name__}")
    if not torch.is_tensor(chroma) or chroma.shape != (*mfcc.shape[:2], chroma_channels):
        raise ValueError(f"chroma: expected shape {(*mfcc.shape[:2], chroma_channels)} to match mfcc, got "
                         f"{tuple(chroma.shape) if torch.is_tensor(chroma) else type(chroma).__name__}")
    b, t = mfcc.shape[:2]
    if not 0 < t <= max_frames:
        raise ValueError(f"mfcc: {t} frames; the model accepts 1..{max_frames} (ModelConfig.max_frames)")
    return b, t


def check_bones(name: str, bones: torch.Tensor, *, batch: int | None = None,
                frames: int | None = None) -> None:
    """Validate a (b, t, 23, 3) bone tensor, optionally its batch size and frame count."""
    if not torch.is_tensor(bones) or bones.ndim != 4 or bones.shape[-2:] != (NUM_BONES, 3):
        got = tuple(bones.shape) if torch.is_tensor(bones) else type(bones).__name__
        raise ValueError(f"{name}: expected a (b, t, {NUM_BONES}, 3) tensor, got {got}")
    if batch is not None and bones.shape[0] != batch:
        raise ValueError(f"{name}: batch size {bones.shape[0]}, expected {batch}")
    if frames is not None and bones.shape[1] != frames:
        raise ValueError(f"{name}: {bones.shape[1]} frames, expected {frames}")


def check_beats(beat_frames: torch.Tensor, beat_mask: torch.Tensor, *, batch: int, frames: int,
                max_beats: int | None = None) -> None:
    """Validate beat slots: (b, B) integer frames and bool mask; valid frames inside [0, T)."""
    if not torch.is_tensor(beat_frames) or beat_frames.ndim != 2 or beat_frames.shape[0] != batch \
            or beat_frames.dtype.is_floating_point:
        got = (tuple(beat_frames.shape), str(beat_frames.dtype)) if torch.is_tensor(beat_frames) else type(beat_frames).__name__
        raise ValueError(f"beat_frames: expected a ({batch}, B) integer tensor, got {got}")
    if not torch.is_tensor(beat_mask) or beat_mask.shape != beat_frames.shape or beat_mask.dtype != torch.bool:
        got = (tuple(beat_mask.shape), str(beat_mask.dtype)) if torch.is_tensor(beat_mask) else type(beat_mask).__name__
        raise ValueError(f"beat_mask: expected a {tuple(beat_frames.shape)} bool tensor, got {got}")
    if max_beats is not None and beat_frames.shape[1] > max_beats:
        raise ValueError(f"beat_frames: {beat_frames.shape[1]} slots, the model has {max_beats} (max_beats)")
    valid = beat_frames[beat_mask]
    if valid.numel() and (int(valid.min()) < 0 or int(valid.max()) >= frames):
        raise ValueError(f"beat_frames: valid beats must lie in [0, {frames}), got "
                         f"{int(valid.min())}..{int(valid.max())}")
