"""Generation speed of this checkout against another one (e.g. main), side by side in one run.

For a synthesised 3-minute song (120 BPM), each checkout dances with its own bundled model:

1. end to end through the CLI, the process start included (``python -m danceanyway generate
   SONG --format npz,bvh``, or ``--formats`` of your choice: ``npz,bvh,mp4`` is the default
   of the command);
2. the ``generate()`` call alone, after a warm-up song, in a fresh process per checkout
   (``--no-call`` leaves it out).

The checkouts alternate, ``--repeats`` times each, and the table gives the median seconds and
the real-time factor (seconds of song per second of work), with this checkout's ratio to the
other's. Take it on an idle machine.

Usage: ``python benchmarks/bench_against.py --other ../main-checkout [--seconds 180] [--repeats 3]
[--formats npz,bvh,mp4] [--no-call]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_name  # benchmarks/_machine.py
from bench_generate import make_song  # the same synthesised song

HERE = Path(__file__).resolve().parents[1]

CALL = """
import sys, time, warnings
import torch
warnings.simplefilter("ignore")
try:
    from danceanyway.dancer import generate
except ImportError:  # a checkout from before the Dancer
    from danceanyway.pipeline import generate
try:
    from danceanyway.model_file import load_model
except ImportError:  # a checkout from before the pipeline split
    from danceanyway.pipeline import load_model
loaded = load_model(None, device="cpu")
generate(sys.argv[2], model=loaded, fps=30, seed=0)
t = time.perf_counter()
generate(sys.argv[1], model=loaded, fps=30, seed=0)
print(time.perf_counter() - t)
"""


def cli_seconds(tree: Path, song: Path, out: Path, formats: str) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "danceanyway", "generate", str(song), "-o", str(out),
                    "--format", formats, "--overwrite", "--quiet"], check=True, env=env, cwd=tree,
                   capture_output=True)
    return time.perf_counter() - start


def call_seconds(tree: Path, song: Path, warmup: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    proc = subprocess.run([sys.executable, "-c", CALL, str(song), str(warmup)], check=True, env=env,
                          cwd=tree, capture_output=True, text=True)
    return float(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--other", required=True, help="the other checkout (e.g. main)")
    parser.add_argument("--seconds", type=float, default=180.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--formats", default="npz,bvh", help="the CLI's --format (default: npz,bvh)")
    parser.add_argument("--no-call", action="store_true", help="time the CLI only")
    args = parser.parse_args()
    trees = {"this checkout": HERE, "other": Path(args.other).resolve()}
    work = Path(tempfile.mkdtemp(prefix="bench_against_"))
    song = make_song(work / "song.wav", args.seconds)
    warmup = make_song(work / "warmup.wav", 10.0)
    times: dict[str, dict[str, list[float]]] = {name: {"cli": [], "call": []} for name in trees}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            times[name]["cli"].append(cli_seconds(tree, song, work / name.replace(" ", "_"), args.formats))
            if not args.no_call:
                times[name]["call"].append(call_seconds(tree, song, warmup))
    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs; {args.seconds / 60:g}-minute song, "
          f"--format {args.formats}, median of {args.repeats}; other = {trees['other']}\n")
    print("| checkout | CLI end to end s | × real time | generate() s | × real time |")
    print("|---|---:|---:|---:|---:|")
    med = {n: {k: statistics.median(v) if v else float("nan") for k, v in t.items()} for n, t in times.items()}
    for name, m in med.items():
        print(f"| {name} | {m['cli']:.2f} | {args.seconds / m['cli']:.1f} | {m['call']:.2f} | "
              f"{args.seconds / m['call']:.1f} |")
    this, other = med["this checkout"], med["other"]
    print(f"\nthis / other: CLI {this['cli'] / other['cli']:.3f}, generate() {this['call'] / other['call']:.3f}")


if __name__ == "__main__":
    main()
