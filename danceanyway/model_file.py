"""A model file, loaded once for any number of songs: :class:`LoadedModel` and
:func:`load_model` (the bundled ``assets/demo.pt`` by default).

A file may also hold a second set of networks under :data:`NO_GENRE_NETWORKS`, the ones that
dance when no genre is asked (the bundled model's, docs/design/genres.md): the file's seed bank
and configs serve both. :func:`attach_no_genre_networks` writes such a file, with the attached
networks' "no genre" vectors set to the mean of their genres danced to their own song
(:func:`no_genre_as_own_music_mean`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import torch

from .checkpoint import NO_GENRE_NETWORKS, load_checkpoint, save_checkpoint
from .config import NO_ABLATION, NO_BPS, STAGES, Ablation, AudioConfig, ClipConfig, ModelConfig
from .devices import resolve_device
from .errors import CheckpointError, DanceAnyWayError
from .genres import GENRES, genre_index
from .io import file_sha256
from .models import DanceAnyWayModel
from .models.encoders import GenreEmbedding

ASSETS = Path(__file__).resolve().parent / "assets"
BUNDLED_CHECKPOINT = ASSETS / "demo.pt"
BUNDLED_SONG = ASSETS / "example.wav"


@dataclass
class LoadedModel:
    """A model file, loaded once and reusable across songs (``generate(..., model=loaded)``)."""

    model: Any  # DanceAnyWayModel, in eval mode on ``device``
    audio_config: AudioConfig
    clip_config: ClipConfig
    seed_bank: Mapping[str, Any] | None
    device: Any  # torch.device
    checkpoint: str | None = None
    checkpoint_sha256: str | None = None
    ablation: Ablation = NO_ABLATION  # NO_BPS: trained without BPS (the paper's -BPS row)
    no_genre_model: Any = None  # DanceAnyWayModel that dances without a genre, where the file has one

    def networks_for(self, genre: str | None) -> "LoadedModel":
        """The model that dances ``genre``: the file's no-genre networks for None where it has
        them, itself otherwise."""
        if genre is None and self.no_genre_model is not None:
            return replace(self, model=self.no_genre_model, no_genre_model=None)
        return self


def load_model(checkpoint: str | os.PathLike | None = None, *, device: Any = "auto") -> LoadedModel:
    """Load a model file (``kind="model"``); ``None`` is the bundled ``assets/demo.pt``.

    Raises
    ------
    CheckpointError
        Naming the file if it is missing, unreadable, a training checkpoint, or its weights do
        not fit its config.
    """
    return read_model_file(checkpoint, resolve_device(device))


def read_model_file(checkpoint: str | os.PathLike | None, device: torch.device) -> LoadedModel:
    """:func:`load_model` for a device already resolved (``generate``'s door resolved it)."""
    if checkpoint is None:
        if not BUNDLED_CHECKPOINT.is_file():
            raise CheckpointError(
                f"{BUNDLED_CHECKPOINT}: the bundled model is missing from this installation; "
                f"pass --checkpoint with a model file"
            )
        checkpoint = BUNDLED_CHECKPOINT
    path = Path(checkpoint)
    payload = load_checkpoint(path, require=("model_config", "state_dict"))
    if payload.get("kind") != "model":
        raise CheckpointError(
            f"{path}: kind={payload.get('kind')!r}, expected a model file (kind='model'); "
            f"training checkpoints are exported to model files by `danceanyway train`"
        )
    try:
        audio_config = AudioConfig.from_dict(dict(payload.get("audio_config", {})))
        clip_config = ClipConfig.from_dict(dict(payload.get("clip_config", {})))
        model = DanceAnyWayModel.from_payload(payload)
        no_genre = payload.get(NO_GENRE_NETWORKS)
        no_genre_model = None if no_genre is None else DanceAnyWayModel.from_payload(no_genre)
    except DanceAnyWayError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    except (RuntimeError, KeyError, TypeError, ValueError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: weights do not match the model config ({reason[:200]})") from None
    _check_trained(payload, path)
    if no_genre is not None:
        _check_trained(no_genre, path)
        no_genre_model.to(device).eval()
    model.to(device).eval()
    bank = payload.get("seed_bank")
    return LoadedModel(model=model, audio_config=audio_config, clip_config=clip_config,
                       seed_bank=bank, device=device, checkpoint=str(path),
                       checkpoint_sha256=file_sha256(path),
                       ablation=str(payload.get("ablation", "none")), no_genre_model=no_genre_model)


def _check_trained(payload: dict[str, Any], path: Path) -> None:
    """Refuse a model file whose networks were not all trained, or whose weights are not finite.

    ``RUN/model.pt`` is written after every stage, so after an interrupted run it may hold only
    BPS: its untrained RPS and trajectory would dance (badly, with metres of jitter) without a
    word. Finish the run with ``danceanyway train --resume``.
    """
    ablation = str(payload.get("ablation", NO_ABLATION))
    needed = [s for s in STAGES if not (s == "bps" and ablation == NO_BPS)]
    stages = payload.get("stages")
    missing = [s for s in needed if s not in (stages or [])] if stages is not None else []
    if missing:
        raise CheckpointError(f"{path}: stage(s) {', '.join(missing)} not trained (the file has "
                              f"{', '.join(stages) or 'none'}); finish it with `danceanyway train --resume`")
    for name, tensor in payload["state_dict"].items():
        if torch.is_tensor(tensor) and tensor.is_floating_point() and not torch.isfinite(tensor).all():
            raise CheckpointError(f"{path}: weights {name} contain NaN or infinite values")


def attach_no_genre_networks(model_file: str | os.PathLike, no_genre_file: str | os.PathLike,
                             out: str | os.PathLike) -> Path:
    """Write ``out``: ``model_file`` with ``no_genre_file``'s networks as the ones that dance
    without a genre (:data:`NO_GENRE_NETWORKS`), their "no genre" vectors replaced by the mean
    of the genres that ``model_file``'s seed bank records as danced to their own song
    (:func:`no_genre_as_own_music_mean`). Weights equal in both files are stored once.

    Raises
    ------
    CheckpointError
        Naming the file that is not a trained model file, or whose clip geometry or audio
        features differ from ``model_file``'s (its windows would not fit the song's).
    """
    main = _model_payload(Path(model_file))
    other = _model_payload(Path(no_genre_file))
    for key in ("audio_config", "clip_config"):
        if dict(main.get(key, {})) != dict(other.get(key, {})):
            raise CheckpointError(f"{no_genre_file}: its {key} differs from {model_file}'s")
    if other.get("ablation", NO_ABLATION) != NO_ABLATION:
        raise CheckpointError(f"{no_genre_file}: an ablation ({other['ablation']}) cannot dance the default")
    genres = int(dict(other["model_config"]).get("genres", 0))
    if genres not in (0, len(GENRES)):
        raise CheckpointError(f"{no_genre_file}: its networks know {genres} genres, not the {len(GENRES)} "
                              f"of danceanyway.genres")
    shared = main["state_dict"]
    attached = no_genre_as_own_music_mean(other, own_music_genres(main.get("seed_bank")))
    state = {name: shared[name] if name in shared and shared[name].shape == w.shape
             and torch.equal(shared[name], w) else w for name, w in attached.items()}
    main[NO_GENRE_NETWORKS] = {"model_config": other["model_config"], "state_dict": state,
                               "stages": other.get("stages")}
    return save_checkpoint(out, main)


def own_music_genres(bank: Mapping[str, Any] | None) -> list[str]:
    """The genres of a seed bank's windows danced to their own song (the bundled model's: the
    four ballroom genres), in :data:`GENRES` order; none for a bank that does not record them."""
    if bank is None or "genre" not in bank or "own_music" not in bank:
        return []
    own = torch.as_tensor(bank["genre"])[torch.as_tensor(bank["own_music"]).bool()]
    return [GENRES[i] for i in sorted(set(own.tolist())) if 0 <= i < len(GENRES)]


def no_genre_as_own_music_mean(payload: dict[str, Any], genres: list[str]) -> dict[str, Any]:
    """``payload``'s weights with the "no genre" vector of every genre table (the networks'
    inputs, and the FiLM where there is one) set to the mean of ``genres``' vectors; unchanged
    for networks without a genre input or for no ``genres``.

    The "no genre" slot learns on the :data:`~danceanyway.training.config.GENRE_DROPOUT` fifth
    of the clips danced to their own song, the genres' vectors on the other four fifths. Their
    (unweighted) mean is "a dance of those genres, which one unsaid", learnt on four times the
    clips: on the validation songs over seeds 0-9 it lifted MD_k from 0.61x to 0.72x the
    dancers' at the same FID (docs/findings/motion-diversity.md). The weights keep their dtypes.
    """
    original = payload["state_dict"]
    if not genres:
        return dict(original)
    model = DanceAnyWayModel.from_payload(payload)
    tables = [m.table.weight for m in model.modules() if isinstance(m, GenreEmbedding)]
    rows = [genre_index(g) for g in genres]
    with torch.no_grad():
        for weight in tables:
            weight[-1] = weight[rows].mean(0)
    return {name: w.to(original[name].dtype) for name, w in model.state_dict().items()}  # the same names (strict load)


def _model_payload(path: Path) -> dict[str, Any]:
    """A model file's payload, checked to load and to be trained."""
    read_model_file(path, torch.device("cpu"))
    return load_checkpoint(path, require=("model_config", "state_dict"))


def as_loaded(model: Any, device: torch.device) -> LoadedModel:
    """A :class:`LoadedModel` as it is, or a bare DanceAnyWayModel wrapped: clip geometry from its
    config, default audio, no seed bank, moved to ``device`` (resolved)."""
    if isinstance(model, LoadedModel):
        return model
    dev = device
    cfg = getattr(model, "cfg", None)
    clip_config = cfg.clip_config() if isinstance(cfg, ModelConfig) else ClipConfig()
    model.to(dev).eval()
    return LoadedModel(model=model, audio_config=AudioConfig(), clip_config=clip_config,
                       seed_bank=None, device=dev)
