"""The evaluation protocol of published tables (Bailando/EDGE), over folders of motions.

1. read every motion of both folders (:mod:`~danceanyway.metrics.motion_io`) and bring it to
   60 fps, the rate every metric is defined at (the paper generates at 10 fps);
2. FID and diversity: kinetic and geometric features of the first ``max_seconds`` (20 s = 1200
   frames) of each motion, GT and generated alike, after subtracting the first frame's root
   position (x, y and z) from every joint of every frame; both sets z-normalised with the GT
   statistics only;
3. BAS: the whole motion as stored, against the beats of its music (optional);
4. PFC: the whole motion, brought to 30 fps by keeping every other frame.

Shape legend: T frames, 24 joints.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ..errors import ConfigError, DatasetError, MotionFormatError
from ..io import atomic_path
from .beat import beat_alignment_score, motion_beats, motion_velocity, music_beats_from_audio
from .geometric import geometric_features
from .kinetic import kinetic_features
from .motion_io import Motion, check_fps, check_joints, list_motion_files, load_motion, resample_joints
from .pfc import pfc
from .stats import diversity, fid, normalize

PROTOCOL_FPS = 60.0
MUSIC_SUFFIXES: tuple[str, ...] = (".wav", ".mp3", ".flac", ".ogg")
# AIST++ sequence name: genre_situation_camera_dancer_music_choreography
_AISTPP_NAME = re.compile(r"^g[A-Z]{2}_s[A-Z]{2}_c[^_]+_d\d+_(m[A-Z]{2}\d)_ch\d+")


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


def music_candidates(name: str, music_dir: str | os.PathLike) -> list[Path]:
    """Audio files that may hold the music of motion ``name``, in the order they are tried.

    ``<name>.<ext>`` first, then, for AIST++ sequence names, the music id (5th field):
    ``gBR_sBM_cAll_d04_mBR0_ch01`` -> ``mBR0.<ext>``; ext in wav, mp3, flac, ogg.
    """
    music_dir = Path(music_dir)
    stems = [name]
    match = _AISTPP_NAME.match(name)
    if match:
        stems.append(match.group(1))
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


def _read_set(folder: Path, *, fps: float, progress: bool, label: str) -> list[Motion]:
    files = list_motion_files(folder)
    motions = []
    for path in tqdm(files, desc=f"reading {label}", disable=not progress, leave=False):
        m = load_motion(path, fps=fps)
        joints = resample_joints(m.joints, src_fps=m.fps, dst_fps=PROTOCOL_FPS)
        motions.append(Motion(name=m.name, path=m.path, joints=joints, fps=PROTOCOL_FPS))
    if len(motions) < 2:
        raise DatasetError(
            f"{folder}: {len(motions)} motion, FID and diversity need at least 2"
        )
    return motions


def _features(
    motions: list[Motion], *, max_seconds: float | None, progress: bool, label: str,
) -> tuple[np.ndarray, np.ndarray]:
    kin, geo = [], []
    for m in tqdm(motions, desc=f"features {label}", disable=not progress, leave=False):
        try:
            k, g = protocol_features(m.joints, fps=PROTOCOL_FPS, max_seconds=max_seconds)
        except MotionFormatError as exc:
            raise MotionFormatError(f"{m.path}: {exc}") from exc
        kin.append(k)
        geo.append(g)
    return np.stack(kin), np.stack(geo)


def _bas(
    motions: list[Motion], music_dir: Path, cache: dict[Path, np.ndarray], *, progress: bool, label: str,
) -> float | None:
    scores = []
    for m in tqdm(motions, desc=f"beats {label}", disable=not progress, leave=False):
        music = find_music(m.name, music_dir)
        if music not in cache:
            cache[music] = music_beats_from_audio(music, fps=PROTOCOL_FPS)
        scores.append(beat_alignment_score(m.joints, cache[music], fps=PROTOCOL_FPS))
    scores = [s for s in scores if not math.isnan(s)]
    return float(np.mean(scores)) if scores else None


def evaluate_folders(
    gt_dir: str | os.PathLike,
    pred_dir: str | os.PathLike,
    *,
    music_dir: str | os.PathLike | None = None,
    fps: float = 60.0,
    max_seconds: float | None = 20.0,
    progress: bool = False,
) -> dict[str, dict[str, float | None]]:
    """Table-1 metrics of a folder of generated motions against a folder of ground truth.

    Parameters
    ----------
    gt_dir, pred_dir : str or PathLike
        Folders of motion files (npz / AIST++ pkl / EDGE pkl), at least 2 each.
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
    gt_dir, pred_dir = Path(gt_dir), Path(pred_dir)
    fps = check_fps(fps)
    if max_seconds is not None and not (max_seconds > 0):
        raise ConfigError(f"max_seconds: {max_seconds!r}, expected a positive number of seconds or None")
    if music_dir is not None and not Path(music_dir).is_dir():
        raise DatasetError(f"{music_dir}: music folder does not exist")

    # 1. read and bring to 60 fps
    gt = _read_set(gt_dir, fps=fps, progress=progress, label="gt")
    pred = _read_set(pred_dir, fps=fps, progress=progress, label="pred")

    # 2. FID / diversity on the root-zeroed first max_seconds
    gt_k, gt_g = _features(gt, max_seconds=max_seconds, progress=progress, label="gt")
    pr_k, pr_g = _features(pred, max_seconds=max_seconds, progress=progress, label="pred")
    gt_k, pr_k = normalize(gt_k, pr_k)
    gt_g, pr_g = normalize(gt_g, pr_g)
    result: dict[str, dict[str, float | None]] = {
        "pred": {"fid_k": fid(gt_k, pr_k), "fid_g": fid(gt_g, pr_g),
                 "div_k": diversity(pr_k), "div_g": diversity(pr_g)},
        "gt": {"div_k": diversity(gt_k), "div_g": diversity(gt_g)},
    }

    # 3. BAS on whole motions
    if music_dir is not None:
        cache: dict[Path, np.ndarray] = {}
        result["pred"]["bas"] = _bas(pred, Path(music_dir), cache, progress=progress, label="pred")
        result["gt"]["bas"] = _bas(gt, Path(music_dir), cache, progress=progress, label="gt")

    # 4. PFC on whole motions
    for key, motions in (("pred", pred), ("gt", gt)):
        result[key]["pfc"] = float(np.mean([pfc(m.joints, fps=PROTOCOL_FPS) for m in motions]))
    return result


def _cell(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{round(value, digits) + 0.0:.{digits}f}"  # + 0.0 turns -0.0 (round-off) into 0.0


def format_table(result: dict[str, dict[str, float | None]]) -> str:
    """Table-1 style text for the output of :func:`evaluate_folders`.

    Columns FID_k FID_g Div_k Div_g BAS PFC; the GT row has no FID (it is the reference).
    """
    columns = (("FID_k", "fid_k", 2), ("FID_g", "fid_g", 2), ("Div_k", "div_k", 2),
               ("Div_g", "div_g", 2), ("BAS", "bas", 4), ("PFC", "pfc", 4))
    rows = [("Ground truth", result.get("gt", {})), ("Prediction", result.get("pred", {}))]
    cells = [[_cell(values.get(key), digits) for _, key, digits in columns] for _, values in rows]
    # columns as wide as their widest cell, two spaces apart, so large values never merge
    widths = [max(len(title), *(len(row[i]) for row in cells)) for i, (title, _, _) in enumerate(columns)]
    name_width = max(len(name) for name, _ in rows)
    lines = [" " * name_width + "".join(f"  {t:>{w}}" for (t, _, _), w in zip(columns, widths))]
    for (name, _), row in zip(rows, cells):
        lines.append(f"{name:<{name_width}}" + "".join(f"  {c:>{w}}" for c, w in zip(row, widths)))
    return "\n".join(lines)


def plot_beat_alignment(
    path: str | os.PathLike,
    *,
    gt_joints: np.ndarray,
    pred_joints: np.ndarray,
    music_beats: np.ndarray,
    fps: float = 60.0,
) -> Path:
    """The paper's Fig. 4: kinetic velocity over time, GT vs generated, music beats marked.

    Plots the smoothed velocity BAS uses (metres per second), one panel per motion, with the
    music beats as vertical lines and the motion beats (velocity minima) as dots. Written
    atomically as a PNG.

    Parameters
    ----------
    path : str or PathLike
        Output PNG.
    gt_joints, pred_joints : np.ndarray [shape=(T, J, 3)]
        Whole motions at ``fps`` (lengths may differ).
    music_beats : np.ndarray [shape=(nb,)]
        Music beat frames at ``fps``.
    fps : float

    Returns
    -------
    Path
    """
    from matplotlib.figure import Figure  # plotting is optional; keep the import local

    fps = check_fps(fps)
    beats = np.asarray(music_beats, dtype=np.float64).reshape(-1)
    fig = Figure(figsize=(10, 4.5), dpi=120)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, (label, joints, color) in zip(
        axes, (("Ground truth", gt_joints, "tab:blue"), ("Generated", pred_joints, "tab:orange"))
    ):
        joints = check_joints(joints, name=label.lower(), min_frames=2, num_joints=None)
        vel = motion_velocity(joints, fps=fps) * fps
        t = np.arange(vel.size) / fps
        for b in beats[beats < vel.size]:
            ax.axvline(b / fps, color="0.6", lw=0.8, ls="--")
        mb = motion_beats(joints, fps=fps)
        ax.plot(t, vel, color=color, lw=1.4, label=label)
        ax.plot(mb / fps, vel[mb], "o", color=color, ms=3)
        ax.set_ylabel("velocity (m/s)")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)  -  dashed: music beats, dots: motion beats")
    fig.suptitle("Beat alignment: kinetic velocity")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    return Path(path)
