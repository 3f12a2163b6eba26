"""The targets of the bundled model, measured on the Dance-with-Melody test split in one run.

For every test sequence, each model dances the 30 s of the song that the real dancer danced
(from the capture's start in the song), seeded from the model file's seed bank (``generate``'s
default), at 60 fps. Each row is compared with the real dancers of the same 30 s:

- speed: mean joint speed relative to the pelvis (m/s), and its ratio to the ground truth;
- last/first: speed in the last 10 s over the first 10 s (chaining must not die out);
- MD_k, MD_g, FID_k, FID_g, BAS: the protocol's (``danceanyway.protocol``) over these 30 s
  windows, against the reference set of ``evaluate --dwm`` (the first 30 s of all 36 real
  dances), whose statistics normalise the features; the Ground Truth row is the 6 real test
  dances scored the same way (its FID is the floor: real dancers against real dancers);
- a music-agnostic baseline: 30 s of a random real *training* sequence for each test song.

It prints a markdown table with a check of every target, writes the numbers as JSON, and
writes a filmstrip PNG of ground truth vs the first model for two test songs.

Usage::

    .venv/bin/python scripts/dwm_targets.py --dwm ../shared/datasets/dance-with-melody \\
        NEW=danceanyway/assets/demo.pt OLD=runs/old_demo.pt --out runs/targets
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from danceanyway.data.dwm import DwmDataset  # noqa: E402
from danceanyway.metrics import PROTOCOL_FPS, BeatCache, aggregate_scores, motion_scores  # noqa: E402
from danceanyway.protocol import gt_joints  # noqa: E402

FPS = PROTOCOL_FPS


def body_speed(joints: np.ndarray) -> float:
    """Mean joint speed relative to the pelvis, m/s."""
    rel = joints - joints[:, :1]
    return float(np.linalg.norm(np.diff(rel, axis=0), axis=-1).mean() * FPS)


def generate_rows(models: list[tuple[str, str]], dataset: DwmDataset, tests: list[str],
                  seconds: float, seed: int, cache: Path) -> dict[str, dict[str, np.ndarray]]:
    """Each model's dances; kept in ``cache`` (keyed by the model file's sha256, seconds and
    seed) so a rerun only scores again."""
    import hashlib

    import torch

    from danceanyway.pipeline import generate, load_model

    torch.set_num_threads(1)
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, path in models:
        sha = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
        kept = cache / f"{sha}_{seconds:g}s_seed{seed}.npz"
        if kept.exists():
            with np.load(kept) as npz:
                out[name] = {seq: npz[seq] for seq in tests}
            continue
        loaded = load_model(path, device="cpu")
        out[name] = {}
        for k, seq in enumerate(tests):
            start = dataset.music_start(seq)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                dance = generate(dataset.music_path(seq), model=loaded, start=start,
                                 end=start + seconds, fps=FPS, seed=seed + k)
            out[name][seq] = dance.joints
            print(f"  {name}: {seq} done", file=sys.stderr)
        cache.mkdir(parents=True, exist_ok=True)
        np.savez(kept, **out[name])
    return out


def random_real(dataset: DwmDataset, tests: list[str], seconds: float, seed: int
                ) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    train = dataset.sequences("train")
    n = int(seconds * FPS)
    out = {}
    for seq in tests:
        joints = gt_joints(dataset, train[int(rng.integers(len(train)))])
        i0 = int(rng.integers(0, max(1, joints.shape[0] - n)))
        out[seq] = joints[i0:i0 + n]
    return out


def score(rows: dict[str, dict[str, np.ndarray]], gt: dict[str, np.ndarray], dataset: DwmDataset,
          seconds: float) -> dict[str, dict[str, float | None]]:
    """Every row against the real dancers of the same windows (``gt``); features are normalised
    with the statistics of the reference set, the first ``seconds`` of all 36 real dances (as
    ``evaluate --dwm`` does): with only the 6 test windows, a geometric feature that happens to
    be constant in them divides by ~0 (std + 1e-10, the reference code's rule) and FID_g / MD_g
    explode for any motion that shows it."""
    beats = BeatCache()
    ten = 10 * FPS

    def scores(motions: dict[str, np.ndarray]) -> list:
        return [motion_scores(seq, j, music_beats=beats(dataset.music_path(seq), dataset.music_start(seq)),
                              max_seconds=seconds) for seq, j in motions.items()]

    reference = scores({seq: gt_joints(dataset, seq) for seq in dataset.names})
    table: dict[str, dict[str, float | None]] = {}
    gt_speed = float(np.mean([body_speed(j) for j in gt.values()]))
    for name, motions in {"Ground Truth": gt, **rows}.items():
        agg = aggregate_scores(reference, scores(motions))
        speed = float(np.mean([body_speed(j) for j in motions.values()]))
        last_first = float(np.mean([body_speed(j[-ten:]) / max(body_speed(j[:ten]), 1e-9)
                                    for j in motions.values()]))
        row = {"speed": speed, "speed_ratio": speed / gt_speed, "last_first": last_first,
               "div_k": agg["pred"]["div_k"], "div_g": agg["pred"]["div_g"],
               "bas": agg["pred"]["bas"], "fid_k": agg["pred"]["fid_k"], "fid_g": agg["pred"]["fid_g"]}
        table[name] = row
    return table


def checks(table: dict[str, dict[str, float | None]], new: str, old: str | None) -> list[str]:
    g, n = table["Ground Truth"], table[new]
    lines = [
        ("speed 0.7-1.3x GT", 0.7 <= n["speed_ratio"] <= 1.3, f"{n['speed_ratio']:.2f}x"),
        ("last 10 s >= 0.7x first 10 s", n["last_first"] >= 0.7, f"{n['last_first']:.2f}"),
        ("MD_k >= 0.6x GT", n["div_k"] >= 0.6 * g["div_k"], f"{n['div_k'] / g['div_k']:.2f}x"),
        ("MD_g >= 0.6x GT", n["div_g"] >= 0.6 * g["div_g"], f"{n['div_g'] / g['div_g']:.2f}x"),
        ("BAS >= 0.9x GT", n["bas"] >= 0.9 * g["bas"], f"{n['bas'] / g['bas']:.2f}x"),
    ]
    if old is not None:
        o = table[old]
        lines += [("FID_k <= 0.5x old model", n["fid_k"] <= 0.5 * o["fid_k"], f"{n['fid_k'] / o['fid_k']:.2f}x"),
                  ("FID_g <= 0.5x old model", n["fid_g"] <= 0.5 * o["fid_g"], f"{n['fid_g'] / o['fid_g']:.2f}x")]
    return [f"| {what} | {value} | {'met' if ok else 'NOT met'} |" for what, ok, value in lines]


def fmt(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, help="Dance-with-Melody folder")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--split", default="test", choices=("test", "val"),
                        help="the songs danced (default test; val for choosing between training runs)")
    parser.add_argument("--old", default="OLD", help="row name of the old bundled model (FID target)")
    parser.add_argument("--out", required=True, help="folder for targets.json and filmstrip.png")
    parser.add_argument("models", nargs="+", metavar="NAME=MODEL",
                        help="model files; the first is the one the targets are checked for")
    args = parser.parse_args()
    dataset = DwmDataset(args.dwm)
    tests = dataset.sequences(args.split)
    n = int(args.seconds * FPS)
    gt = {seq: gt_joints(dataset, seq)[:n] for seq in tests}
    models = [tuple(m.split("=", 1)) for m in args.models]
    rows = generate_rows(models, dataset, tests, args.seconds, args.seed, Path(args.out) / "dances")
    rows["Random real clips"] = random_real(dataset, tests, args.seconds, args.seed)
    table = score(rows, gt, dataset, args.seconds)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "targets.json").write_text(json.dumps({"tests": tests, "seconds": args.seconds,
                                                   "rows": table}, indent=2) + "\n")
    print(f"DWM {args.split} split ({len(tests)} songs x {args.seconds:g} s, seed bank, 60 fps)\n")
    print("| Method | speed m/s | × GT | last/first 10 s | FID_k | FID_g | MD_k | MD_g | BAS |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, r in table.items():
        print(f"| {name} | {fmt(r['speed'])} | {fmt(r['speed_ratio'])} | {fmt(r['last_first'])} | "
              f"{fmt(r['fid_k'])} | {fmt(r['fid_g'])} | {fmt(r['div_k'])} | {fmt(r['div_g'])} | "
              f"{fmt(r['bas'], 4)} |")
    new = models[0][0]
    print(f"\n| target ({new}) | measured | |\n|---|---:|---|")
    print("\n".join(checks(table, new, args.old if args.old in table else None)))
    from danceanyway.export.video import render_filmstrip

    times = [2.0, 6.0, 10.0, 14.0, 18.0, 22.0, 26.0, 29.5]
    strip = []
    for seq in tests[:2]:
        strip += [(f"{seq}\nreal dancer", gt[seq]), (f"{seq}\n{new}", rows[new][seq])]
    render_filmstrip(out / "filmstrip.png", strip, fps=FPS, times=times, overwrite=True)
    print(f"\nwrote {out / 'targets.json'} and {out / 'filmstrip.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
