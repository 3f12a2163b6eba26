"""The stick-figure mp4 of a dance, this checkout against another one, side by side in one run.

Each checkout renders the same 60 s dance (``bench_export.long_dance``, 30 fps, 640x480, with
the synthesised song muxed in) through its own ``export.video.render_video``, in a fresh process,
the checkouts alternating ``--repeats`` times. The table gives the median seconds, the
milliseconds per frame and the file size, and this checkout's speed-up over the other.

Usage: ``python benchmarks/bench_video.py --other ../main-checkout [--seconds 60] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from _machine import machine_line  # benchmarks/_machine.py
from bench_export import long_dance  # the same synthetic dance
from bench_generate import make_song  # the same synthesised song

HERE = Path(__file__).resolve().parents[1]

CALL = """
import sys, time
import numpy as np
from danceanyway.export.video import render_video
joints = np.load(sys.argv[1])
start = time.perf_counter()
render_video(sys.argv[2], joints=joints, fps=30, audio_path=sys.argv[3], title="bench", overwrite=True)
print(time.perf_counter() - start)
"""


def render_seconds(tree: Path, joints: Path, out: Path, song: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, "-c", CALL, str(joints), str(out), str(song)], check=True, env=env,
                          cwd=tree, capture_output=True, text=True)
    return float(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--other", required=True, help="the other checkout (e.g. main)")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    trees = {"this checkout": HERE, "other": Path(args.other).resolve()}
    work = Path(tempfile.mkdtemp(prefix="bench_video_"))
    joints = work / "joints.npy"
    np.save(joints, np.asarray(long_dance(args.seconds, 30).joints, dtype=np.float32))
    song = make_song(work / "song.wav", args.seconds)
    times: dict[str, list[float]] = {name: [] for name in trees}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            times[name].append(render_seconds(tree, joints, work / f"{name.replace(' ', '_')}.mp4", song))
    frames = int(args.seconds * 30)
    print(f"machine: {machine_line()}; a {args.seconds:g} s dance at 30 fps, 640x480, with its song; "
          f"median of {args.repeats}; other = {trees['other']}\n")
    print("| checkout | seconds | ms / frame | × real time | MB |\n|---|---:|---:|---:|---:|")
    med = {name: statistics.median(t) for name, t in times.items()}
    for name, seconds in med.items():
        size = (work / f"{name.replace(' ', '_')}.mp4").stat().st_size / 1e6
        print(f"| {name} | {seconds:.2f} | {1000 * seconds / frames:.1f} | {args.seconds / seconds:.1f} | {size:.1f} |")
    print(f"\nthis checkout is {med['other'] / med['this checkout']:.1f}x faster")


if __name__ == "__main__":
    main()
