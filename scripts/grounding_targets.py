"""Issue 32's targets, measured on held-out songs: before and after grounding, in one run.

Dances (the bundled model, or ``--checkpoint``), each 30 s of a Dance-with-Melody *test* song
from where its dancer started, at 30 fps:

- every test song without ``--genre`` and with each of the 14 genres, seed 0;
- for the floor: the first ``--heading-songs`` test songs whole, without ``--genre``, seeds 0
  and 1 (``heading_spread`` of their farthest points, and the share of time each spends
  within 0.5 m of its farthest distance).

Each is danced twice, through ``output_motion(ground=False)`` (before: every earlier
version's motion) and as ``generate`` dances it now (after). The real dancers' own 30 s are
measured the same way. Prints a markdown table per group and writes the numbers as JSON.

Usage::

    .venv/bin/python scripts/grounding_targets.py --dwm ../shared/datasets/dance-with-melody --out runs/grounding
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import danceanyway  # noqa: E402
from danceanyway import pipeline, upsample  # noqa: E402
from danceanyway.data.dwm import DwmDataset  # noqa: E402
from danceanyway.genres import GENRES  # noqa: E402
from danceanyway.metrics import grounding as g  # noqa: E402
from danceanyway.motion import read_motion, resample_joints  # noqa: E402

FPS = 30
SECONDS = 30.0


def measure(joints: np.ndarray) -> dict[str, float]:
    """The per-dance targets of issue 32."""
    height, _ = g.lowest_foot(joints)
    rise = g.window_rise(joints, fps=FPS)
    return {"on_floor": g.on_floor_share(joints), "median_height": float(np.median(height)),
            "rise": float(rise.max()) if rise.size else 0.0, "slide": g.planted_slide(joints, fps=FPS),
            "wrist": g.wrist_speed(joints, fps=FPS), "near_farthest": g.time_near_farthest(joints),
            "max_travel": float(np.linalg.norm(joints[:, 0, [0, 2]] - joints[:1, 0, [0, 2]], axis=-1).max())}


def dance(song: Path, *, start: float | None, seconds: float | None, genre: str | None, seed: int,
          ground: bool, checkpoint: str | None) -> np.ndarray:
    pipeline.output_motion = partial(upsample.output_motion, ground=ground)
    try:
        end = None if seconds is None else (start or 0.0) + seconds
        return danceanyway.generate(song, checkpoint=checkpoint, seed=seed, fps=FPS, start=start, end=end,
                                    genre=genre).joints.astype(np.float64)
    finally:
        pipeline.output_motion = upsample.output_motion


def table(title: str, rows: dict[str, dict[str, float]]) -> str:
    keys = ["on_floor", "median_height", "rise", "slide", "wrist", "near_farthest", "max_travel"]
    lines = [f"### {title}", "", "| dances | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for label, row in rows.items():
        lines.append(f"| {label} | " + " | ".join(f"{row[k]:.3f}" for k in keys) + " |")
    return "\n".join(lines)


def summarise(dances: list[dict[str, float]]) -> dict[str, float]:
    """Worst case over dances: the lowest on-floor share, the highest of the rest."""
    out = {k: float(max(d[k] for d in dances)) for k in dances[0]}
    out["on_floor"] = float(min(d["on_floor"] for d in dances))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", type=Path, required=True)
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--heading-songs", type=int, default=4)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    args.out.mkdir(parents=True, exist_ok=True)
    data = DwmDataset(args.dwm)
    songs = {seq: (args.dwm / seq / "audio.mp3", data.music_start(seq)) for seq in data.sequences("test")}
    results: dict[str, dict] = {"per_dance": {}, "summary": {}}
    real = []
    for seq in songs:
        motion = read_motion(args.dwm / seq)
        joints = resample_joints(np.asarray(motion.joints, dtype=np.float64), src_fps=motion.fps, dst_fps=FPS)
        real.append(measure(joints[: int(SECONDS * FPS)]))
    results["summary"]["real dancers (test, 30 s)"] = summarise(real)
    for ground in (False, True):
        label = "after" if ground else "before"
        for genre in (None,) + GENRES:
            rows = []
            for seq, (song, start) in songs.items():
                m = measure(dance(song, start=start, seconds=SECONDS, genre=genre, seed=0, ground=ground,
                                  checkpoint=args.checkpoint))
                results["per_dance"][f"{label} {genre or 'auto'} {seq}"] = m
                rows.append(m)
            results["summary"][f"{label} {genre or 'no --genre'}"] = summarise(rows)
        headings, near = [], []
        for seq, (song, _) in list(songs.items())[: args.heading_songs]:
            for seed in (0, 1):
                joints = dance(song, start=None, seconds=None, genre=None, seed=seed, ground=ground,
                               checkpoint=args.checkpoint)
                headings.append(joints)
                near.append(g.time_near_farthest(joints))
        results["summary"][f"{label} floor"] = {"heading_spread": g.heading_spread(headings),
                                                "max_near_farthest": float(max(near)),
                                                "headings_deg": [float(np.degrees(np.arctan2(*g.farthest_heading(j)[::-1])))
                                                                 for j in headings]}
    print(table("worst dance per group (30 s, seed 0)",
                {k: v for k, v in results["summary"].items() if "floor" not in k}))
    for label in ("before", "after"):
        print(f"\n{label} floor: {json.dumps(results['summary'][f'{label} floor'])}")
    (args.out / "grounding_targets.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
