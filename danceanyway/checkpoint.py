"""Checkpoint files: plain dicts of tensors, written atomically, read with ``weights_only=True``.

A checkpoint never holds pickled Python objects, so ``torch.load(path, weights_only=True)``
reads it and a file from an untrusted source cannot run code. Every file carries
``format`` / ``format_version`` so an incompatible or foreign file is refused with a clear
:class:`CheckpointError` instead of a KeyError deep inside ``load_state_dict``.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import Any

import torch

from .version import __version__
from .errors import CheckpointError
from .io import atomic_write_bytes

FORMAT = "danceanyway"
FORMAT_VERSION = 1
#: A model file's second set of networks, the ones that dance without a genre (model_file.py).
NO_GENRE_NETWORKS = "no_genre_networks"
_COMMON = {"kind", "format", "format_version", "package_version", "model_config", "audio_config", "clip_config"}
#: Every entry a file of each kind may hold (model files: ``DanceAnyWayModel.model_payload`` and
#: the trainer; training checkpoints: ``training.state.save_train_state``). An entry no kind has
#: is refused before it is used: a crafted file cannot smuggle in an unknown (large) tensor.
KNOWN_KEYS = {
    "model": _COMMON | {"state_dict", "stages", "seed_bank", "ablation", NO_GENRE_NETWORKS},
    "train": _COMMON | {"stage", "train_config", "nets", "optimizers", "epoch", "step", "best_val",
                        "best_epoch", "finished", "rng"},
}


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any]) -> Path:
    """Write ``payload`` (plain dicts, lists, numbers, strings, tensors) to ``path`` atomically.

    ``format``, ``format_version`` and ``package_version`` are added.
    """
    payload = dict(payload)
    payload.setdefault("format", FORMAT)
    payload.setdefault("format_version", FORMAT_VERSION)
    payload.setdefault("package_version", __version__)
    buf = io.BytesIO()
    torch.save(payload, buf)
    return atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: str | os.PathLike, *, map_location: Any = "cpu",
                    require: tuple[str, ...] = ()) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises :class:`CheckpointError` naming the file if it is missing, unreadable, truncated, not
    a danceanyway checkpoint, of a newer format, or lacks any key in ``require``.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        with warnings.catch_warnings():  # torch's notes on foreign pickles: the error below says it
            warnings.simplefilter("ignore")
            # mmap: a tensor's bytes are read when used, so an entry refused below costs nothing
            payload = torch.load(path, map_location=map_location, weights_only=True, mmap=True)
    except Exception as exc:  # torch raises many types for corrupt files
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(
            f"{path}: not a readable checkpoint: corrupt, truncated or not a PyTorch file ({reason[:120]})"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a danceanyway checkpoint")
    version = payload.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise CheckpointError(f"{path}: checkpoint format version {version!r} is not a positive integer; "
                              f"the file is damaged or was not written by danceanyway")
    if version > FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format version {version!r} is newer than this package supports "
            f"({FORMAT_VERSION}); upgrade danceanyway"
        )
    unknown = sorted(set(payload) - set().union(*KNOWN_KEYS.values()))
    if unknown:  # (an entry of another kind is the kind check's business: "expected a model file")
        raise CheckpointError(f"{path}: unknown entries {unknown[:5]}; the file was not written by "
                              f"danceanyway or was altered")
    missing = [key for key in require if key not in payload]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {missing}")
    return payload
