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

from _machine import best_of, cpu_name  # benchmarks/_machine.py


def synthetic_motions(n: int, frames: int, seed: int = 0) -> list[np.ndarray]:
    rest = np.zeros((24, 3))
    for j in range(1, 24):
        rest[j] = rest[PARENTS[j]] + REST_OFFSETS[j]
    rng = np.random.default_rng(seed)
    return [rest[None] + np.array([0, 0.95, 0]) + np.cumsum(rng.normal(0, 0.004, (frames, 24, 3)), 0)
            for _ in range(n)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=int, default=40)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--songs", type=int, default=10,
                        help="distinct songs in the end-to-end run, at most 10 (AIST++ test+val has 10)")
    args = parser.parse_args()
    if not 1 <= args.songs <= 10:
        parser.error(f"--songs must be 1..10 (one AIST++ music digit each), got {args.songs}")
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
    end_to_end(motions, gt, fps=fps, songs=args.songs, seconds=args.seconds)


def end_to_end(motions: list[np.ndarray], gt: list[np.ndarray], *, fps: int, songs: int,
               seconds: float) -> None:
    """`danceanyway metrics --gt --pred --music --json` as a user runs it: files, music beats."""
    import contextlib
    import io
    import tempfile
    from pathlib import Path

    import soundfile as sf

    from danceanyway.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for name in ("gt", "pred", "music"):
            (root / name).mkdir()
        sr = 22050
        t = np.arange(int(seconds * sr)) / sr
        for k in range(songs):  # a click track per song, tempo 80..125 BPM
            period = 60.0 / (80 + 5 * k)
            y = 0.5 * np.sin(2 * np.pi * 1000 * t) * (np.mod(t, period) < 0.02)
            sf.write(root / "music" / f"mBR{k}.wav", y.astype(np.float32), sr)
        for i, (p, g) in enumerate(zip(motions, gt)):
            stem = f"gBR_sBM_cAll_d04_mBR{i % songs}_ch{i:02d}"  # AIST++ names: music = 5th field
            np.savez(root / "pred" / f"{stem}.npz", joints=p, fps=np.array(float(fps)))
            np.savez(root / "gt" / f"{stem}.npz", joints=g, fps=np.array(float(fps)))
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            rc = cli(["metrics", "--gt", str(root / "gt"), "--pred", str(root / "pred"),
                      "--music", str(root / "music"), "--json"])
        elapsed = time.perf_counter() - t0
    print(f"\nend to end: `danceanyway metrics --gt --pred --music --json`, {len(motions)} + "
          f"{len(gt)} npz files, {songs} songs of {seconds:g} s (beats extracted from audio, "
          f"librosa's first import included): {elapsed:.1f} s (exit {rc})")


if __name__ == "__main__":
    main()
