"""Figures of the grounding step (issue 32): the bundled model's dance before and after it.

- ``grounding_side.png``: a side-view filmstrip (the dancer seen from its left, the floor
  line drawn) of the same dance before and after grounding, one frame every ``--step`` s;
- ``grounding_feet.png``: the lowest foot joint's height over 30 s, before and after, with the
  window seams (t = 2 + 5k s) marked;
- with ``--dwm FOLDER``, ``dwm_floor.png``: a Dance-with-Melody dancer's lowest foot joint over
  its capture, on the one tracked floor (``floor="track"``, what ``convert`` wrote before issue
  32) and on its legs (``floor="feet"``, the default now), with the share of frames within 3 cm.

"Before" is the same dance through ``upsample.output_motion(..., ground=False)``: the
networks' motion as every earlier version wrote it (lifted where it went below the floor).

Usage::

    .venv/bin/python scripts/grounding_figures.py SONG --start 10 --genre krump --out docs
    .venv/bin/python scripts/grounding_figures.py --dwm ../shared/datasets/dance-with-melody --sequence DANCE_W_14
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

import numpy as np

import danceanyway
from danceanyway import pipeline, upsample
from danceanyway.metrics.grounding import lowest_foot, on_floor_share
from danceanyway.motion import motion_bones, read_motion
from danceanyway.skeleton import PARENTS, bones_to_joints

FPS = 30


def dances(song: str, *, start: float, seconds: float, genre: str | None, seed: int) -> dict[str, np.ndarray]:
    """The same take, before and after grounding: label -> joints at :data:`FPS`."""
    out = {}
    for label, ground in (("before", False), ("after", True)):
        pipeline.output_motion = partial(upsample.output_motion, ground=ground)
        out[label] = danceanyway.generate(song, seed=seed, fps=FPS, start=start, end=start + seconds,
                                          genre=genre).joints.astype(np.float64)
    pipeline.output_motion = upsample.output_motion
    return out


def side_strip(path: Path, rows: dict[str, np.ndarray], *, step: float, seconds: float, title: str) -> None:
    """Side view (z forward to the right, y up) of frames every ``step`` s, one row per motion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = np.arange(0.0, seconds, step)
    fig, axes = plt.subplots(len(rows), 1, figsize=(1.0 * len(times), 2.3 * len(rows)), squeeze=False)
    for ax, (label, joints) in zip(axes[:, 0], rows.items()):
        for c, t in enumerate(times):
            frame = joints[int(round(t * FPS))]
            x = frame[:, 2] - frame[0, 2] + 1.0 * c
            for j in range(1, 24):
                ax.plot([x[PARENTS[j]], x[j]], [frame[PARENTS[j], 1], frame[j, 1]], color="#335", lw=1.2)
        ax.axhline(0.0, color="#b44", lw=1.0)
        ax.set_xlim(-0.6, len(times) - 0.4)
        ax.set_ylim(-0.1, 2.0)
        ax.set_aspect("equal")
        ax.set_yticks([0, 1])
        ax.set_xticks(np.arange(len(times)), [f"{t:.0f}s" for t in times], fontsize=7)
        ax.set_title(f"{label}: {title}", fontsize=9, loc="left")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def feet_plot(path: Path, rows: dict[str, np.ndarray], *, title: str) -> None:
    """The lowest foot joint's height over time, before and after, window seams marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 2.8))
    for label, joints in rows.items():
        height, _ = lowest_foot(joints)
        ax.plot(np.arange(len(height)) / FPS, 100 * height, lw=1.0, label=label)
    seconds = len(next(iter(rows.values()))) / FPS
    for seam in np.arange(2.0, seconds, 5.0):
        ax.axvline(seam, color="#999", lw=0.6, ls=":")
    ax.axhline(3.0, color="#b44", lw=0.6, ls="--", label="3 cm")
    ax.set_xlabel("seconds (dotted: window starts, t = 2 + 5k)")
    ax.set_ylabel("lowest foot joint, cm")
    ax.set_title(title, fontsize=9, loc="left")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def dwm_floor_plot(path: Path, folder: Path) -> None:
    """A Dance-with-Melody capture's lowest foot joint on its tracked floor and on its legs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    motion = read_motion(folder)
    fig, ax = plt.subplots(figsize=(9, 2.8))
    for floor, label in (("track", "one tracked floor (before)"), ("feet", "on the legs (now)")):
        joints = bones_to_joints(*motion_bones(motion, fps=FPS, floor=floor))
        height, _ = lowest_foot(joints)
        share = on_floor_share(joints)
        ax.plot(np.arange(len(height)) / FPS, 100 * height, lw=0.8, label=f"{label}: {100 * share:.0f} % within 3 cm")
    ax.axhline(3.0, color="#b44", lw=0.6, ls="--")
    ax.set_xlabel("seconds of the capture")
    ax.set_ylabel("lowest foot joint, cm")
    ax.set_title(f"{folder.name}, the real dancer as convert writes it", fontsize=9, loc="left")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("song", nargs="?")
    parser.add_argument("--dwm", type=Path, default=None, help="draw dwm_floor.png of --sequence instead")
    parser.add_argument("--sequence", default="DANCE_W_14")
    parser.add_argument("--start", type=float, default=0.0)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--genre", default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--step", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=Path("docs"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.dwm is not None:
        dwm_floor_plot(args.out / "dwm_floor.png", args.dwm / args.sequence)
        print(f"wrote {args.out / 'dwm_floor.png'}")
        return
    if args.song is None:
        parser.error("a song, or --dwm")
    rows = dances(args.song, start=args.start, seconds=args.seconds, genre=args.genre, seed=args.seed)
    title = f"{Path(args.song).parent.name or args.song}, {args.genre or 'no --genre'}, seed {args.seed}"
    side_strip(args.out / "grounding_side.png", rows, step=args.step, seconds=min(args.seconds, 12.0), title=title)
    feet_plot(args.out / "grounding_feet.png", rows, title=title)
    print(f"wrote {args.out / 'grounding_side.png'} and {args.out / 'grounding_feet.png'}")


if __name__ == "__main__":
    main()
