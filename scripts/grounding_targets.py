"""Issue 32's targets, measured on held-out songs, for the checkout that runs it.

Dances (the bundled model, or ``--checkpoint``), each 30 s of a Dance-with-Melody *test* song
from where its dancer started, at 30 fps:

- every test song without ``--genre`` and with each of the 14 genres, seed 0;
- for the floor: the first ``--heading-songs`` test songs whole, without ``--genre``, seeds 0
  and 1 (``heading_spread`` of their farthest points, and the share of time each spends
  within 0.5 m of its farthest distance).

The real dancers' own 30 s are measured the same way (as this checkout's ``convert`` reads
them). Writes ``LABEL.json`` (with the pelvis paths of the floor's dances); ``--compare A.json
B.json ...`` prints them side by side (and ``--paths PNG`` draws each run's paths), so that
today's main (a checkout of it, with this file and ``danceanyway/metrics/grounding.py``
copied in) and this checkout are measured by the same code in one sitting.

Usage::

    .venv/bin/python scripts/grounding_targets.py --dwm ../shared/datasets/dance-with-melody --label after --out runs/grounding
    .venv/bin/python scripts/grounding_targets.py --compare runs/grounding/before.json runs/grounding/after.json \
        --paths docs/grounding_paths.png
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np

import danceanyway
from danceanyway.data.dwm import DwmDataset
from danceanyway.genres import GENRES
from danceanyway.metrics import grounding as g
from danceanyway.motion import motion_bones, read_motion
from danceanyway.skeleton import JOINT_INDEX, bones_to_joints

FPS = 30
SECONDS = 30.0
KEYS = ["on_floor", "median_height", "rise", "slide", "wrist", "knee", "near_farthest", "max_travel"]


def knee_angle(joints: np.ndarray) -> float:
    """Median inner angle of both knees (degrees; 180 = straight)."""
    angles = []
    for side in ("left", "right"):
        hip, knee, ankle = (JOINT_INDEX[f"{side}_{p}"] for p in ("hip", "knee", "ankle"))
        a, b = joints[:, hip] - joints[:, knee], joints[:, ankle] - joints[:, knee]
        cos = np.sum(a * b, -1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return float(np.median(np.concatenate(angles)))


def measure(joints: np.ndarray) -> dict[str, float]:
    """The per-dance targets of issue 32 (and the knees)."""
    height, _ = g.lowest_foot(joints)
    rise = g.window_rise(joints, fps=FPS)
    return {"on_floor": g.on_floor_share(joints), "median_height": float(np.median(height)),
            "rise": float(rise.max()) if rise.size else 0.0, "slide": g.planted_slide(joints, fps=FPS),
            "wrist": g.wrist_speed(joints, fps=FPS), "knee": knee_angle(joints),
            "near_farthest": g.time_near_farthest(joints),
            "max_travel": float(np.linalg.norm(joints[:, 0, [0, 2]] - joints[:1, 0, [0, 2]], axis=-1).max())}


def summarise(dances: list[dict[str, float]]) -> dict[str, float]:
    """Worst case over dances (the lowest on-floor share, the highest of the rest; the knees'
    median)."""
    out = {k: float(max(d[k] for d in dances)) for k in dances[0]}
    out["on_floor"] = float(min(d["on_floor"] for d in dances))
    out["knee"] = float(np.median([d["knee"] for d in dances]))
    return out


def real_dancers(dwm: Path, songs: dict) -> dict[str, float]:
    rows = []
    for seq in songs:
        bones, root = motion_bones(read_motion(dwm / seq), fps=FPS)
        rows.append(measure(bones_to_joints(bones, root)[: int(SECONDS * FPS)]))
    return summarise(rows)


def measure_checkout(args: argparse.Namespace) -> dict:
    data = DwmDataset(args.dwm)
    songs = {seq: (args.dwm / seq / "audio.mp3", data.music_start(seq)) for seq in data.sequences("test")}
    out: dict = {"summary": {"real dancers (test, 30 s)": real_dancers(args.dwm, songs)}, "seconds": 0.0}
    for genre in (None,) + GENRES:
        rows = []
        for song, start in songs.values():
            t0 = time.perf_counter()
            rows.append(measure(danceanyway.generate(song, checkpoint=args.checkpoint, seed=0, fps=FPS, start=start,
                                                     end=start + SECONDS, genre=genre).joints.astype(np.float64)))
            out["seconds"] += time.perf_counter() - t0
        out["summary"][genre or "no --genre"] = summarise(rows)
    dances, near = [], []
    for song, _ in list(songs.values())[: args.heading_songs]:
        for seed in (0, 1):
            dances.append(danceanyway.generate(song, checkpoint=args.checkpoint, seed=seed, fps=10).joints)
            near.append(g.time_near_farthest(dances[-1]))
    out["floor"] = {"heading_spread": g.heading_spread(dances), "max_near_farthest": float(max(near)),
                    "headings_deg": [round(float(np.degrees(np.arctan2(*g.farthest_heading(j)[::-1]))))
                                     for j in dances]}
    out["paths"] = [np.round(j[:, 0, [0, 2]] - j[:1, 0, [0, 2]], 3).tolist() for j in dances]
    return out


def plot_paths(runs: dict[str, dict], path: Path) -> None:
    """Each run's floor dances seen from above: the pelvis path from the start (a dot at the end)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 4.4), squeeze=False)
    for ax, (label, run) in zip(axes[0], runs.items()):
        for xz in map(np.asarray, run.get("paths", [])):
            ax.plot(xz[:, 0], xz[:, 1], lw=0.8)
            ax.plot(*xz[-1], "o", ms=3, color=ax.lines[-1].get_color())
        ax.add_patch(plt.Circle((0, 0), 4.5, fill=False, ls="--", lw=0.8, color="grey"))
        ax.set(title=f"{label}: spread {run['floor']['heading_spread']:.2f}", xlim=(-5, 5), ylim=(-5, 5),
               aspect="equal", xlabel="x (m)", ylabel="z (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def compare(paths: list[Path]) -> str:
    runs = {p.stem: json.loads(p.read_text()) for p in paths}
    lines = ["| dances | run | " + " | ".join(KEYS) + " |", "|---|---" + "|---" * len(KEYS) + "|"]
    first = next(iter(runs.values()))
    for group in first["summary"]:
        for label, run in runs.items():
            row = run["summary"].get(group)
            if row is not None:
                lines.append(f"| {group} | {label} | " + " | ".join(f"{row.get(k, float('nan')):.3f}" for k in KEYS) + " |")
    lines.append("")
    for label, run in runs.items():
        lines.append(f"- {label}: floor {json.dumps(run['floor'])}; 90 dances of 30 s in {run['seconds']:.0f} s")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", type=Path)
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--heading-songs", type=int, default=4)
    parser.add_argument("--label", default="after")
    parser.add_argument("--out", type=Path, default=Path("runs/grounding"))
    parser.add_argument("--compare", type=Path, nargs="+")
    parser.add_argument("--paths", type=Path, default=None, help="with --compare: draw the runs' floor paths here")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    if args.compare:
        print(compare(args.compare))
        if args.paths:
            plot_paths({p.stem: json.loads(p.read_text()) for p in args.compare}, args.paths)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    result = measure_checkout(args)
    (args.out / f"{args.label}.json").write_text(json.dumps(result, indent=1))
    print(compare([args.out / f"{args.label}.json"]))


if __name__ == "__main__":
    main()
