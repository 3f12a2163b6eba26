"""Time every metric on the protocol's size: 40 motions of 20 s at 60 fps (1200 frames).

Usage: python benchmarks/bench_metrics.py [--motions 40] [--seconds 20] [--repeats 3]
Prints one table (best of --repeats) and the machine it ran on.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from danceanyway.metrics import (
    beat_alignment_score, diversity, fid, geometric_features, kinetic_features, normalize, pfc,
    root_zeroed,
)
from danceanyway.skeleton import PARENTS, REST_OFFSETS

from _machine import cpu_name  # benchmarks/_machine.py


def synthetic_motions(n: int, frames: int, seed: int = 0) -> list[np.ndarray]:
    rest = np.zeros((24, 3))
    for j in range(1, 24):
        rest[j] = rest[PARENTS[j]] + REST_OFFSETS[j]
    rng = np.random.default_rng(seed)
    return [rest[None] + np.array([0, 0.95, 0]) + np.cumsum(rng.normal(0, 0.004, (frames, 24, 3)), 0)
            for _ in range(n)]


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=int, default=40)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    fps = 60
    frames = int(args.seconds * fps)
    motions = [root_zeroed(m) for m in synthetic_motions(args.motions, frames)]
    gt = [root_zeroed(m) for m in synthetic_motions(args.motions, frames, seed=1)]
    music_beats = np.arange(15, frames, 30)  # 120 BPM
    kin = np.stack([kinetic_features(m) for m in motions])
    kin_gt = np.stack([kinetic_features(m) for m in gt])
    geo = np.stack([geometric_features(m) for m in motions])
    geo_gt = np.stack([geometric_features(m) for m in gt])

    def fid_div():
        for a, b in ((kin_gt, kin), (geo_gt, geo)):
            na, nb = normalize(a, b)
            fid(na, nb)
            diversity(na)
            diversity(nb)

    rows = [
        ("kinetic features", lambda: [kinetic_features(m) for m in motions]),
        ("geometric features", lambda: [geometric_features(m) for m in motions]),
        ("FID + diversity (k, g)", fid_div),
        ("BAS (beats given)", lambda: [beat_alignment_score(m, music_beats) for m in motions]),
        ("PFC", lambda: [pfc(m) for m in motions]),
    ]
    results = [(name, best_of(fn, args.repeats)) for name, fn in rows]
    total = sum(t for _, t in results)
    print(f"machine: {cpu_name()}, {os.cpu_count()} cores, numpy {np.__version__}, "
          f"python {platform.python_version()}")
    print(f"workload: {args.motions} motions x {frames} frames ({args.seconds:g} s at {fps} fps), "
          f"best of {args.repeats}")
    print(f"| {'metric':<24} | {'total (s)':>9} | {'per motion (ms)':>15} |")
    print(f"|{'-' * 26}|{'-' * 10}:|{'-' * 16}:|")
    for name, t in results + [("all", total)]:
        print(f"| {name:<24} | {t:>9.3f} | {1000 * t / args.motions:>15.2f} |")


if __name__ == "__main__":
    main()
