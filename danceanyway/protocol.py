"""The paper's Table 1 protocol end to end: generate for a split of AIST++, score, report.

Steps of :func:`evaluate_checkpoint`, each a function of its own:

1. check inputs (dataset, checkpoint, splits, seconds, output folder)
2. the sequences to generate for, and the ground-truth reference set
3. load the model once
4. one dance per sequence: the first 2 s of its ground truth as the seed motion, the first
   ``seconds`` of its song as the music, 60 fps; saved to ``OUT/pred/<seq>.npz``
5. per-motion scores of the generated dances (features, BAS, PFC)
6. per-motion scores of the reference set, streamed (AIST++ has 1,363 reference motions; their
   joints are never all held in memory at once)
7. Table-1 numbers, ``report.json``, ``report.md`` and ``beat_alignment.png``

Which frames each metric sees follows REFERENCE §4 (the Bailando/EDGE protocol): FID and
diversity on the first ``seconds`` (20 s = 1,200 frames) of every motion, root-zeroed,
normalised with the ground-truth statistics only; BAS on the whole motion against the beats of
its music; PFC on the whole motion at 30 fps. The metric math lives in
:mod:`danceanyway.metrics`; this module only decides what is fed to it.

Shape legend: T frames at 60 fps, 24 joints.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import soundfile as sf
from tqdm import tqdm

from .version import __version__
from .audio import load_audio, quiet_c_stderr
from .checkpoint import load_checkpoint
from .data import SPLITS
from .data.registry import DatasetKind, open_datasets, registry
from .errors import CheckpointError, ConfigError, DatasetError, MotionFormatError, OutputExistsError
from .io import atomic_write_text, check_out_folder, check_writable, read_json
from .metrics import (
    PROTOCOL_FPS, BeatCache, MotionScores, aggregate_scores, markdown_table, motion_scores,
    plot_beat_alignment,
)
from .metrics.evaluate import GT_KEYS, PRED_KEYS, clean
from .motion.formats.npz import read_npz
from .dancer import Dancer

DEFAULT_SECONDS = 20.0
REPORT_JSON, REPORT_MD, FIGURE, PRED_DIR = "report.json", "report.md", "beat_alignment.png", "pred"
REFERENCE_LIST = "reference.txt"

# --------------------------------------------------------------------------------------------
# The report


def report_markdown(report: Mapping[str, Any], *, label: str = "DanceAnyWay") -> str:
    """``report.md``: the Table-1 rows of one report and the protocol it was measured under."""
    proto = report["protocol"]
    lines = [
        f"# Evaluation: {label}", "",
        markdown_table([(label, report["pred"])], gt=report["gt"]), "",
        "↓ lower is better, ↑ higher is better, → closer to Ground Truth is better. "
        "MD = multimodal diversity (mean pairwise distance of normalised features).", "",
        "## Protocol", "",
        f"- generated: {proto['n_sequences']} sequences of split {proto['split']}, the first "
        f"{proto['seconds']:g} s of each song at {proto['fps']} fps, seeded with the first "
        f"{proto['seed_seconds']:g} s of the ground truth (seed {proto['seed']})",
        f"- reference: {proto['n_reference']} ground-truth motions ({proto['reference']})",
        f"- FID / MD: first {proto['seconds']:g} s of every motion, root-zeroed, GT-only "
        "normalisation; BAS: whole motion vs. its music beats; PFC: whole motion at 30 fps",
        f"- checkpoint: `{proto['checkpoint']}` (sha256 `{proto['checkpoint_sha256']}`)",
        f"- danceanyway {proto['package_version']}",
    ]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Protocol helpers


def parse_splits(text: str) -> tuple[str, ...]:
    """``"test+val"`` -> ``("test", "val")``; names from ``data.SPLITS``, duplicates dropped."""
    names = [part.strip() for part in str(text).split("+")]
    if not names or any(not n for n in names):
        raise ConfigError(f"--split {text!r}: expected split names joined by '+', e.g. test+val")
    unknown = [n for n in names if n not in SPLITS]
    if unknown:
        raise ConfigError(f"--split {text!r}: unknown split {unknown[0]!r}, expected names from {list(SPLITS)}")
    return tuple(dict.fromkeys(names))


def sequence_seed(seed: int, seq: str) -> int:
    """The generation seed of one sequence: a hash of (seed, name), independent of split order."""
    digest = hashlib.sha256(f"{int(seed)}:{seq}".encode()).hexdigest()
    return int(digest[:15], 16)


def _song_seconds(path: Path) -> float:
    try:
        with quiet_c_stderr():
            return float(sf.info(str(path)).duration)
    except Exception:  # formats soundfile cannot read: decode with the package's loader
        rate = 8000  # only the length is needed
        return float(load_audio(path, sample_rate=rate).shape[0]) / rate


def _check_inputs(*, sources: Mapping[str, Any], checkpoint: Any, out_dir: Any,
                  splits: Any, seconds: Any, seed: Any, overwrite: bool) -> tuple[Any, tuple[str, ...]]:
    kinds = [k for k in registry().values() if k.evaluable and sources.get(k.name) is not None]
    if len(kinds) > 1:
        raise ConfigError(f"give one dataset, not {' and '.join('--' + k.name for k in kinds)}")
    if checkpoint is None or not Path(checkpoint).is_file():
        raise CheckpointError(f"{checkpoint}: checkpoint not found (--checkpoint expects a model file)")
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not math.isfinite(seconds) \
            or seconds <= 0:
        raise ConfigError(f"--seconds {seconds!r}: expected a positive number of seconds")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ConfigError(f"--seed {seed!r}: expected an integer in [0, 2**63)")
    (dataset,) = open_datasets(sources, evaluable=True)
    splits = registry()[dataset.kind].eval_splits if splits is None else splits
    splits = parse_splits(splits) if isinstance(splits, str) else tuple(splits)
    if not splits:
        raise ConfigError("splits: expected at least one split name")
    out_dir = Path(out_dir)
    check_out_folder(out_dir, flag="--out")
    check_writable(out_dir / REPORT_JSON, overwrite=overwrite)
    return dataset, splits


def _generate_one(*, dataset: Any, seq: str, dancer: Dancer, seconds: float, seed: int, path: Path,
                  tag: dict[str, Any], overwrite: bool) -> np.ndarray:
    """Joints of the dance for ``seq``, generated or (resuming) read back from ``path``."""
    if path.exists():
        previous = None
        try:
            previous = read_npz(path)
        except MotionFormatError:
            pass
        if previous is not None and previous["metadata"].get("evaluate") == tag and not overwrite:
            return np.asarray(previous["joints"], dtype=np.float64)
        if not overwrite:
            raise OutputExistsError(
                f"{path}: exists but was not generated with this checkpoint, seed and --seconds "
                f"(pass --overwrite to regenerate every dance)"
            )
    music = dataset.music_path(seq)
    start = dataset.music_start(seq)
    # The song may be shorter than the window: then all of it (end=None) is danced.
    end = start + float(seconds) if _song_seconds(music) > start + seconds else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # beatless-audio fallback is in the metadata
        take = dancer.take(seed=seed, genre=dance_genre(dataset, seq, dancer.loaded), start=start or None, end=end,
                           fps=PROTOCOL_FPS, seed_motion=dataset.seed_source(seq), song_take=False)
        dance = take.dance(music)
    dance.metadata["evaluate"] = tag
    dance.save(path, overwrite=True)
    return np.asarray(dance.joints, dtype=np.float64)


# --------------------------------------------------------------------------------------------
# The protocol


def evaluate_checkpoint(*, sources: Mapping[str, Any], checkpoint: str | os.PathLike,
                        out_dir: str | os.PathLike, splits: str | Sequence[str] | None = None,
                        seconds: float = DEFAULT_SECONDS, seed: int = 0, device: Any = "auto",
                        overwrite: bool = False, progress: bool = False,
                        label: str | None = None) -> dict[str, Any]:
    """Generate for every sequence of ``splits``, score against the reference set, write a report.

    Parameters
    ----------
    sources : mapping
        One dataset the protocol scores against, by its options (the data registry's):
        ``{"aist": DIR, "music": DIR}`` (AIST++ and its songs) or ``{"dwm": DIR}`` (Dance with
        Melody: its genre-stratified split; every sequence is the reference set; each dance
        starts where its capture starts in the song).
    checkpoint : path
        Model file (``kind="model"``).
    out_dir : path
        Report folder: ``pred/<seq>.npz``, ``report.json``, ``report.md``,
        ``beat_alignment.png``, ``reference.txt``.
    splits : str or sequence of str, optional
        ``"test+val"`` or ``("test", "val")`` (the Bailando/EDGE 40-sequence test set); default
        the dataset's (``test+val`` on AIST++, ``test`` on Dance with Melody).
    seconds : float
        Seconds generated per song, and the FID/diversity window of every motion.
    seed : int
        Base seed; each sequence uses :func:`sequence_seed` ``(seed, name)``.
    device : "auto", "cpu", "cuda[:N]"
    overwrite : bool
        Replace an existing report and regenerate every dance. Without it, an existing
        ``report.json`` is refused and dances left by an interrupted run with the same
        checkpoint, seed and seconds are reused.
    progress : bool
        tqdm bars over sequences.
    label : str, optional
        Row name in ``report.md`` (default ``"DanceAnyWay"``, with the ablation if the model
        file records one).

    Returns
    -------
    dict
        The content of ``report.json``: ``{"pred": {fid_k, fid_g, div_k, div_g, bas, pfc},
        "gt": {div_k, div_g, bas, pfc}, "protocol": {...}, "per_sequence": {...}}``.

    Raises
    ------
    DatasetError, CheckpointError, ConfigError, OutputExistsError, AudioError, MotionFormatError
        Naming the folder, file or argument.
    """
    dataset, splits = _check_inputs(sources=sources, checkpoint=checkpoint, out_dir=out_dir, splits=splits,
                                    seconds=seconds, seed=seed, overwrite=overwrite)
    out_dir, seconds = Path(out_dir), float(seconds)
    sequences, reference, figure_seq = _plan(dataset, splits)
    dancer = Dancer(checkpoint, device)
    loaded = dancer.loaded
    info = _model_info(checkpoint)
    label = label or ("DanceAnyWay" if info.get("ablation") in (None, "none")
                      else f"DanceAnyWay ({info['ablation']})")
    beats = BeatCache()
    pred_scores, figure_pred = _score_generated(dataset, sequences, dancer, out_dir=out_dir, seconds=seconds,
                                                seed=seed, overwrite=overwrite, beats=beats,
                                                progress=progress, figure_seq=figure_seq)
    gt_scores, figure_gt = _score_reference(dataset, reference, seconds=seconds, beats=beats,
                                            progress=progress, figure_seq=figure_seq)
    table = aggregate_scores(gt_scores, pred_scores)
    report: dict[str, Any] = {
        "pred": {k: clean(table["pred"][k]) for k in (*PRED_KEYS, "genre_acc") if k in table["pred"]},
        "gt": {k: clean(table["gt"][k]) for k in (*GT_KEYS, "genre_acc") if k in table["gt"]},
        "protocol": _protocol_record(kind=registry()[dataset.kind], splits=splits, seconds=seconds,
                                     seed=seed, checkpoint=checkpoint, loaded=loaded, info=info,
                                     n_sequences=len(sequences), n_reference=len(reference),
                                     figure_seq=figure_seq, label=label),
        "per_sequence": {s.name: {"bas": clean(s.bas), "pfc": clean(s.pfc), "frames": s.frames}
                         for s in pred_scores},
    }
    plot_beat_alignment(out_dir / FIGURE, gt_joints=figure_gt[: figure_pred.shape[0]], pred_joints=figure_pred,
                        music_beats=beats(dataset.music_path(figure_seq), dataset.music_start(figure_seq)),
                        fps=PROTOCOL_FPS)
    atomic_write_text(out_dir / REFERENCE_LIST, "\n".join(reference) + "\n")
    atomic_write_text(out_dir / REPORT_MD, report_markdown(report, label=label))
    # report.json last: its presence means the folder is complete
    atomic_write_text(out_dir / REPORT_JSON, json.dumps(report, indent=2) + "\n")
    return report


def _plan(dataset: Any, splits: tuple[str, ...]) -> tuple[list[str], list[str], str]:
    """The sequences to dance, the reference set and the figure's sequence; every song checked."""
    sequences = list(dict.fromkeys(s for split in splits for s in dataset.sequences(split)))
    if not sequences:
        raise DatasetError(f"{dataset.root}: split {'+'.join(splits)} lists no sequences")
    reference = dataset.reference_sequences()
    for seq in dict.fromkeys(sequences + reference):
        dataset.music_path(seq)
    first_test = next(iter(dataset.sequences("test")), None) if "test" in splits else None
    return sequences, reference, first_test if first_test is not None else sequences[0]


def _score_generated(dataset: Any, sequences: list[str], dancer: Dancer, *, out_dir: Path, seconds: float,
                     seed: int, overwrite: bool, beats: BeatCache, progress: bool, figure_seq: str
                     ) -> tuple[list[MotionScores], np.ndarray]:
    """One dance per sequence, saved to ``pred/`` and scored while it is in memory."""
    scores, figure = [], None
    for seq in tqdm(sequences, desc="generating", unit="seq", disable=not progress):
        tag = {"sequence": seq, "seconds": seconds, "seed": sequence_seed(seed, seq),
               "checkpoint_sha256": dancer.loaded.checkpoint_sha256}
        joints = _generate_one(dataset=dataset, seq=seq, dancer=dancer, seconds=seconds, seed=tag["seed"],
                               path=out_dir / PRED_DIR / f"{seq}.npz", tag=tag, overwrite=overwrite)
        scores.append(motion_scores(seq, joints, max_seconds=seconds,
                                    music_beats=beats(dataset.music_path(seq), dataset.music_start(seq)),
                                    genre=dataset.genre(seq)))
        figure = joints if seq == figure_seq else figure
    return scores, figure


def dwm_window_dances(dataset: Any, seqs: Sequence[str], dancer: Any, *, seconds: float, seed: int,
                      shift: float = 0.0, genre: Any = None) -> dict[str, np.ndarray]:
    """Joints (60 fps) of each sequence's dance of the ``seconds`` its real dancer danced, from
    ``shift`` seconds after the capture's start in the song, seeded as ``generate`` seeds (the
    model's bank, drawn for the take): the dances the choreography scripts score. ``dancer`` is
    a :class:`~danceanyway.dancer.Dancer` (or a loaded model, danced by one); ``genre`` is one
    name for every song, or a function of the sequence (``None``: the music decides)."""
    dancer = dancer if isinstance(dancer, Dancer) else Dancer(model=dancer)
    out = {}
    for seq in seqs:
        start = dataset.music_start(seq) + shift
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # beatless-audio fallback: in the metadata
            out[seq] = dancer.dance(dataset.music_path(seq), start=start, end=start + seconds, fps=PROTOCOL_FPS,
                                    seed=seed, genre=genre(seq) if callable(genre) else genre).joints
    return out


def dance_genre(dataset: Any, seq: str, loaded: Any) -> str | None:
    """The genre a sequence's song is danced in: its dataset's, for a model with a genre input
    (None otherwise: the music decides). Either way the dance is scored against that genre."""
    return dataset.genre(seq) if loaded.model.cfg.genres > 0 else None


def _score_reference(dataset: Any, reference: list[str], *, seconds: float, beats: BeatCache,
                     progress: bool, figure_seq: str) -> tuple[list[MotionScores], np.ndarray]:
    """The reference set, one motion at a time (AIST++ has 1,363; never all in memory)."""
    scores, figure = [], None
    for seq in tqdm(reference, desc="reference", unit="seq", disable=not progress):
        joints = dataset.gt_joints(seq)
        scores.append(motion_scores(seq, joints, max_seconds=seconds,
                                    music_beats=beats(dataset.music_path(seq), dataset.music_start(seq)),
                                    genre=dataset.genre(seq)))
        figure = joints if seq == figure_seq else figure
    if figure is None:  # the figure's sequence is on the ignore list
        figure = dataset.gt_joints(figure_seq)
    return scores, figure


def _protocol_record(*, kind: DatasetKind, splits: tuple[str, ...], seconds: float, seed: int,
                     checkpoint: Any, loaded: Any, info: dict[str, Any], n_sequences: int,
                     n_reference: int, figure_seq: str, label: str) -> dict[str, Any]:
    """``report.json``'s "protocol": what was measured, under which settings."""
    return {
        "split": "+".join(splits), "seconds": seconds, "fps": PROTOCOL_FPS,
        "seed_seconds": loaded.clip_config.seed_frames / loaded.audio_config.fps,
        "n_sequences": n_sequences, "n_reference": n_reference,
        "reference": kind.reference, "dataset": kind.title,
        "seed": int(seed), "checkpoint": str(Path(checkpoint)),
        "checkpoint_sha256": loaded.checkpoint_sha256, "model_stages": info.get("stages"),
        "ablation": info.get("ablation"), "device": str(loaded.device),
        "package_version": __version__, "figure_sequence": figure_seq, "label": label,
    }


def _model_info(checkpoint: str | os.PathLike) -> dict[str, Any]:
    """``stages`` and ``ablation`` recorded in a model file (absent keys -> None)."""
    payload = load_checkpoint(checkpoint)
    stages = payload.get("stages")
    return {"stages": list(stages) if stages is not None else None,
            "ablation": payload.get("ablation")}


def read_report(path: str | os.PathLike) -> dict[str, Any]:
    """Read a ``report.json`` (or the folder holding one); DatasetError naming the file if bad."""
    path = Path(path)
    if path.is_dir():
        path = path / REPORT_JSON
    report = read_json(path, what="report.json", missing="report not found (run `danceanyway evaluate` first)")
    if not isinstance(report, dict) or not all(k in report for k in ("pred", "gt", "protocol")):
        raise DatasetError(f"{path}: expected a report with keys pred, gt and protocol")
    return report
