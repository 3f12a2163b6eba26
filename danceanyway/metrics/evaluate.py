"""The evaluation protocol of published tables (Bailando/EDGE): read, score per motion, aggregate.

One driver serves both front ends: ``danceanyway metrics`` over folders of motions
(:func:`evaluate_folders`) and ``danceanyway evaluate`` over a checkpoint's dances
(:mod:`danceanyway.protocol`). Its steps:

1. read every motion (:func:`danceanyway.motion.read_motion`) and bring it to 60 fps, the rate
   every metric is defined at (the paper generates at 10 fps);
2. score each motion (:func:`motion_scores`): kinetic and geometric features of its first
   ``max_seconds`` (20 s = 1,200 frames) after subtracting the first frame's root position from
   every joint; BAS of the whole motion against the beats of its music; PFC of the whole motion;
3. aggregate (:func:`aggregate_scores`): FID and diversity with both feature sets z-normalised
   with the ground-truth statistics only, means of BAS and PFC;
4. one table (:func:`markdown_table`).

Shape legend: T frames, 24 joints.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from tqdm import tqdm

from ..errors import ConfigError, DatasetError, MotionFormatError
from ..motion import SMPL_FPS, check_fps, check_joints, read_motion, readable_suffixes, resample_joints
from .beat import beat_alignment_score, music_beats_from_audio
from .geometric import geometric_features
from .kinetic import kinetic_features
from .pfc import pfc
from ..genres import metadata_genre, parse_genre
from ..motion.formats.dwm import SEQUENCE_RE as DWM_NAME
from .genre import bundled_classifier
from .stats import diversity, fid, normalize

PROTOCOL_FPS = SMPL_FPS
MUSIC_SUFFIXES: tuple[str, ...] = (".wav", ".mp3", ".flac", ".ogg")
# When a folder holds several files of one name (``generate --format npz,pkl``), the one read is
# the first suffix of this list: the npz holds the dance's own output-rate joints.
SUFFIX_PREFERENCE: tuple[str, ...] = (".npz", ".pkl", ".bvh")
# AIST++ sequence name: genre_situation_camera_dancer_music_choreography
_AISTPP_NAME = re.compile(r"^(g[A-Z]{2})_s[A-Z]{2}_c[^_]+_d\d+_(m[A-Z]{2}\d)_ch\d+")

# Table 1 columns: (title, key, arrow, digits). The arrow says which way is better; "→" means
# closer to the ground-truth row is better (diversity).
COLUMNS: tuple[tuple[str, str, str, int], ...] = (
    ("FID_k", "fid_k", "↓", 2), ("FID_g", "fid_g", "↓", 2), ("MD_k", "div_k", "→", 2),
    ("MD_g", "div_g", "→", 2), ("BAS", "bas", "↑", 4), ("PFC", "pfc", "↓", 4),
)
#: The column of genre accuracy, shown when a row has it (motions with a known genre).
GENRE_COLUMN: tuple[str, str, str, int] = ("Genre acc.", "genre_acc", "↑", 2)
PRED_KEYS: tuple[str, ...] = ("fid_k", "fid_g", "div_k", "div_g", "bas", "pfc")
GT_KEYS: tuple[str, ...] = ("div_k", "div_g", "bas", "pfc")


# ----------------------------------------------------------------------------- per motion

def root_zeroed(joints: np.ndarray) -> np.ndarray:
    """Subtract the first frame's root (pelvis) position from every joint of every frame.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, 24, 3)]

    Returns
    -------
    np.ndarray [shape=(T, 24, 3)]
    """
    joints = np.asarray(joints, dtype=np.float64)
    return joints - joints[:1, :1]


def protocol_features(
    joints: np.ndarray, *, fps: float = PROTOCOL_FPS, max_seconds: float | None = 20.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Kinetic and geometric features of one motion as the FID/diversity protocol sees it.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, 24, 3)]
        Whole motion at ``fps`` (60 in the protocol).
    fps : float
    max_seconds : float or None
        Keep the first ``round(max_seconds * fps)`` frames; ``None`` keeps all.

    Returns
    -------
    (np.ndarray [shape=(72,)], np.ndarray [shape=(32,)])
    """
    fps = check_fps(fps)
    joints = np.asarray(joints, dtype=np.float64)
    if max_seconds is not None:
        joints = joints[: int(round(max_seconds * fps))]
    joints = root_zeroed(check_joints(joints, min_frames=3))
    return kinetic_features(joints, fps=fps), geometric_features(joints, fps=fps)


@dataclass(frozen=True)
class MotionScores:
    """What Table 1 needs from one motion; the set-level numbers are built from these.

    Attributes
    ----------
    name : str
    kinetic : np.ndarray [shape=(72,)] kinetic features of the root-zeroed FID window.
    geometric : np.ndarray [shape=(32,)] geometric features of the same window.
    bas : float
        Beat alignment of the whole motion; NaN when it has no music or no music beat inside it.
    pfc : float
        Physical foot contact of the whole motion (x 10000).
    frames : int
        Length of the motion at 60 fps.
    genre : str or None
        The genre it is meant to be (:func:`motion_genre`), and ``genre_seen`` the
        classifier's name for it; both None when it is not known.
    """

    name: str
    kinetic: np.ndarray
    geometric: np.ndarray
    bas: float
    pfc: float
    frames: int
    genre: str | None = None
    genre_seen: str | None = None


def motion_scores(name: str, joints: np.ndarray, *, music_beats: np.ndarray | None,
                  max_seconds: float | None = 20.0, label: str | None = None,
                  genre: str | None = None, classifier: Any = None) -> MotionScores:
    """Score one motion by the protocol (see the module docstring).

    Parameters
    ----------
    name : str
        The motion's name in the report.
    joints : np.ndarray [shape=(T, 24, 3)]
        The whole motion at 60 fps, metres, y-up, as stored (not root-zeroed).
    music_beats : np.ndarray [shape=(nb,)] or None
        Beat frames of its music at 60 fps (:func:`music_beats_from_audio`); ``None`` leaves
        BAS undefined (NaN).
    max_seconds : float or None
        FID/diversity window from the start; ``None`` uses the whole motion.
    label : str, optional
        What an error message names (default ``"motion NAME"``; the file for folders).
    genre : str, optional
        The genre the motion is meant to be; then the genre classifier (``classifier``, default
        the bundled one) names what it sees in the FID window (genre accuracy).
    """
    try:
        kin, geo = protocol_features(joints, fps=PROTOCOL_FPS, max_seconds=max_seconds)
        bas = (float("nan") if music_beats is None
               else beat_alignment_score(joints, music_beats, fps=PROTOCOL_FPS))
        foot = pfc(joints, fps=PROTOCOL_FPS)
        # over the FID window: what the other set-level numbers see, and bounded in cost
        window = joints if max_seconds is None else joints[: int(round(max_seconds * PROTOCOL_FPS))]
        seen = None if genre is None else (classifier or bundled_classifier()).predict(
            np.asarray(window, dtype=np.float64), fps=PROTOCOL_FPS)
    except MotionFormatError as exc:
        raise MotionFormatError(f"{label or f'motion {name}'}: {exc}") from None
    return MotionScores(name=name, kinetic=kin, geometric=geo, bas=float(bas), pfc=float(foot),
                        frames=int(np.shape(joints)[0]), genre=genre, genre_seen=seen)


class BeatCache:
    """Music beats at 60 fps, computed once per song (AIST++ has 60 songs for 1,408 motions).

    ``start`` (seconds) is the song time of the motion's first frame (Dance with Melody); the
    beats come back relative to it, those before it dropped.
    """

    def __init__(self) -> None:
        self._beats: dict[Path, np.ndarray] = {}

    def __call__(self, path: Path, start: float = 0.0) -> np.ndarray:
        if path not in self._beats:
            self._beats[path] = music_beats_from_audio(path, fps=PROTOCOL_FPS)
        beats = self._beats[path] - int(round(start * PROTOCOL_FPS))
        return beats[beats >= 0]


# ----------------------------------------------------------------------------- aggregation

def _mean_or_none(values: Iterable[float]) -> float | None:
    kept = [v for v in values if not math.isnan(v)]
    return float(np.mean(kept)) if kept else None


def aggregate_scores(gt: Sequence[MotionScores], pred: Sequence[MotionScores]
                     ) -> dict[str, dict[str, float | None]]:
    """Table-1 numbers from per-motion scores.

    Both feature sets are z-normalised with the ground-truth statistics only; the GT row's
    diversity uses the GT features normalised the same way. BAS is the mean over motions with a
    defined score (``None`` if there is none); PFC the mean over motions.

    Parameters
    ----------
    gt, pred : sequence of MotionScores, at least 2 each

    Returns
    -------
    dict
        ``{"pred": {fid_k, fid_g, div_k, div_g, bas, pfc}, "gt": {div_k, div_g, bas, pfc}}``,
        and ``genre_acc`` in a row whose motions have genres (:func:`genre_share`).
    """
    for label, scores in (("ground truth", gt), ("generated", pred)):
        if len(scores) < 2:
            raise DatasetError(f"{label} set: {len(scores)} motion(s), FID and diversity need at least 2")
    gt_k, pr_k = normalize(np.stack([s.kinetic for s in gt]), np.stack([s.kinetic for s in pred]))
    gt_g, pr_g = normalize(np.stack([s.geometric for s in gt]), np.stack([s.geometric for s in pred]))
    result: dict[str, dict[str, float | None]] = {
        "pred": {"fid_k": fid(gt_k, pr_k), "fid_g": fid(gt_g, pr_g),
                 "div_k": diversity(pr_k), "div_g": diversity(pr_g),
                 "bas": _mean_or_none(s.bas for s in pred),
                 "pfc": float(np.mean([s.pfc for s in pred]))},
        "gt": {"div_k": diversity(gt_k), "div_g": diversity(gt_g),
               "bas": _mean_or_none(s.bas for s in gt),
               "pfc": float(np.mean([s.pfc for s in gt]))},
    }
    for row, scores in (("pred", pred), ("gt", gt)):
        share = genre_share(scores)
        if share is not None:
            result[row]["genre_acc"] = share
    return result


def genre_share(scores: Sequence[MotionScores]) -> float | None:
    """Genre accuracy: the share of the motions with a genre that the classifier names as it;
    None if no motion has one."""
    known = [s for s in scores if s.genre is not None]
    return sum(s.genre_seen == s.genre for s in known) / len(known) if known else None


def clean(value: Any) -> float | None:
    """JSON-safe: NaN/inf -> None, numpy scalars -> float."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


# ----------------------------------------------------------------------------- the table

def _cell(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if abs(value) >= 1e6:  # e.g. FID_g when a GT feature is constant (std 0 + 1e-10)
        return f"{value:.3g}"
    return f"{round(value, digits) + 0.0:.{digits}f}"  # + 0.0 turns -0.0 (round-off) into 0.0


def markdown_table(rows: Sequence[tuple[str, Mapping[str, Any]]], *,
                   gt: Mapping[str, Any] | None = None) -> str:
    """Table 1 as markdown: an optional ground-truth row first, then one row per model.

    Parameters
    ----------
    rows : sequence of (label, values)
        ``values`` has the keys of a result's ``"pred"`` entry (missing, ``None``, NaN or inf
        -> "–").
    gt : mapping, optional
        A result's ``"gt"`` entry (no FID: it is the reference).

    Returns
    -------
    str
        Columns FID_k↓ FID_g↓ MD_k→ MD_g→ BAS↑ PFC↓ (→: closer to ground truth is better), and
        Genre acc.↑ when a row has it.
    """
    all_rows = ([("Ground Truth", gt)] if gt is not None else []) + list(rows)
    columns = COLUMNS + ((GENRE_COLUMN,) if any(v.get("genre_acc") is not None for _, v in all_rows) else ())
    header = "| Method | " + " | ".join(f"{t} {a}" for t, _, a, _ in columns) + " |"
    rule = "|---|" + "---:|" * len(columns)
    body = []
    for label, values in all_rows:
        cells = " | ".join(_cell(values.get(key), digits) for _, key, _, digits in columns)
        body.append(f"| {label} | {cells} |")
    return "\n".join([header, rule, *body])


# ----------------------------------------------------------------------------- folders

def music_candidates(name: str, music_dir: str | os.PathLike) -> list[Path]:
    """Audio files that may hold the music of motion ``name``, in the order they are tried.

    ``<name>.<ext>`` first, then, for AIST++ sequence names, the music id (5th field):
    ``gBR_sBM_cAll_d04_mBR0_ch01`` -> ``mBR0.<ext>``; ext in wav, mp3, flac, ogg.
    """
    music_dir = Path(music_dir)
    stems = [name]
    match = _AISTPP_NAME.match(name)
    if match:
        stems.append(match.group(2))
    return [music_dir / f"{stem}{ext}" for stem in stems for ext in MUSIC_SUFFIXES]


def find_music(name: str, music_dir: str | os.PathLike) -> Path:
    """The first existing file of :func:`music_candidates`; :class:`DatasetError` if none."""
    candidates = music_candidates(name, music_dir)
    for path in candidates:
        if path.is_file():
            return path
    tried = ", ".join(sorted({p.stem for p in candidates}))
    raise DatasetError(
        f"{music_dir}: no music for motion '{name}' (tried {tried} with {'/'.join(MUSIC_SUFFIXES)})"
    )


def list_motion_files(folder: str | os.PathLike) -> list[Path]:
    """The motion files of ``folder`` (not recursive), one per name, sorted by name.

    Hidden files (names starting with ".", e.g. temporary files of an atomic write) are skipped.
    A name with several files (``NAME.npz`` and ``NAME.pkl``, as ``generate --format npz,pkl``
    writes them) counts once: the file of the first suffix in :data:`SUFFIX_PREFERENCE`. A file
    of any other suffix is read as it is, so an unknown one is reported.

    Raises :class:`DatasetError` if the folder is missing or holds no files.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: motion folder does not exist")
    files = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    if not files:
        raise DatasetError(f"{folder}: motion folder is empty, expected {' or '.join(readable_suffixes())} files")
    rank = {suffix: i for i, suffix in enumerate(SUFFIX_PREFERENCE)}
    chosen: dict[str, Path] = {}
    for path in files:
        held = chosen.get(path.stem)
        if held is None or rank.get(path.suffix.lower(), len(rank)) < rank.get(held.suffix.lower(), len(rank)):
            chosen[path.stem] = path
    return [chosen[name] for name in sorted(chosen)]


def _score_folder(folder: Path, *, fps: float, max_seconds: float | None, music_dir: Path | None,
                  beats: BeatCache, progress: bool, label: str) -> list[MotionScores]:
    scores = []
    for path in tqdm(list_motion_files(folder), desc=f"scoring {label}", disable=not progress, leave=False):
        motion = read_motion(path, fps=fps, min_frames=3)  # the acceleration window needs 3
        joints = resample_joints(motion.joints, src_fps=motion.fps, dst_fps=PROTOCOL_FPS)
        music = None if music_dir is None else beats(find_music(motion.name, music_dir))
        scores.append(motion_scores(motion.name, joints, music_beats=music, max_seconds=max_seconds,
                                    label=str(path), genre=motion_genre(motion.name, _metadata(motion))))
    if len(scores) < 2:
        raise DatasetError(f"{folder}: {len(scores)} motion, FID and diversity need at least 2")
    return scores


def motion_genre(name: str, metadata: Mapping[str, Any] | None = None) -> str | None:
    """The genre a motion is meant to be: the one a generated dance was asked for (its metadata's
    ``genre``; "auto" is none) or, for a real clip, its dataset's (an AIST++ sequence name or a
    Dance-with-Melody ``DANCE_<G>_<N>``); None if neither says."""
    if metadata and "genre" in metadata:
        return metadata_genre(metadata)
    match = _AISTPP_NAME.match(name) or DWM_NAME.match(name)
    try:
        return parse_genre(match.group(1)) if match else None
    except ConfigError:
        return None


def _metadata(motion: Any) -> dict[str, Any] | None:
    """A dance npz's metadata (its ``genre``), None for other motions."""
    source = getattr(motion, "source", None)
    return source.get("metadata") if isinstance(source, dict) else None


def evaluate_folders(
    gt_dir: str | os.PathLike,
    pred_dir: str | os.PathLike,
    *,
    music_dir: str | os.PathLike | None = None,
    fps: float = PROTOCOL_FPS,
    max_seconds: float | None = 20.0,
    progress: bool = False,
) -> dict[str, dict[str, float | None]]:
    """Table-1 metrics of a folder of generated motions against a folder of ground truth.

    Parameters
    ----------
    gt_dir, pred_dir : str or PathLike
        Folders of motion files (npz / AIST++ pkl / EDGE pkl / BVH), at least 2 each.
    music_dir : str or PathLike, optional
        Folder of music files; enables BAS. A motion ``NAME`` uses ``NAME.wav`` or, for AIST++
        sequence names, the music id (``..._mBR0_...`` -> ``mBR0.wav``).
    fps : float
        Frame rate of files that do not state their own. Every motion is resampled to 60 fps.
    max_seconds : float or None
        Length of the FID/diversity window; ``None`` uses whole motions.
    progress : bool
        Show tqdm progress bars.

    Returns
    -------
    dict
        ``{"pred": {"fid_k", "fid_g", "div_k", "div_g", "bas", "pfc"}, "gt": {"div_k", "div_g",
        "bas", "pfc"}}``; ``"bas"`` only with ``music_dir`` (``None`` if no motion had a music
        beat inside it).
    """
    fps = check_fps(fps)
    if max_seconds is not None and not (max_seconds > 0):
        raise ConfigError(f"max_seconds: {max_seconds!r}, expected a positive number of seconds or None")
    if music_dir is not None and not Path(music_dir).is_dir():
        raise DatasetError(f"{music_dir}: music folder does not exist")
    music = None if music_dir is None else Path(music_dir)
    beats = BeatCache()
    gt, pred = (_score_folder(Path(folder), fps=fps, max_seconds=max_seconds, music_dir=music,
                              beats=beats, progress=progress, label=label)
                for folder, label in ((gt_dir, "gt"), (pred_dir, "pred")))
    result = aggregate_scores(gt, pred)
    if music is None:
        for row in result.values():
            del row["bas"]
    return result
