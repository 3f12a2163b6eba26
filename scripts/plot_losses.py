#!/usr/bin/env python
"""Plot the loss curves of a training run: RUN/<stage>/log.jsonl -> one PNG.

One row per stage found in RUN: training losses per step on the left (every logged component),
the validation loss per epoch on the right (best epoch marked).

    python scripts/plot_losses.py runs/demo --out docs/losses.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

STAGES = ("bps", "rps", "traj")
_SKIP = {"step", "epoch", "type", "stage", "best", "seconds", "val"}


def read_log(path: Path) -> tuple[list[dict], list[dict]]:
    """(step records, epoch records) of one log.jsonl; lines cut short by a kill are skipped."""
    steps, epochs = [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        (epochs if rec.get("type") == "epoch" else steps).append(rec)
    return steps, epochs


def plot_run(run: Path, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    logs = [(s, run / s / "log.jsonl") for s in STAGES if (run / s / "log.jsonl").is_file()]
    if not logs:
        raise SystemExit(f"{run}: no <stage>/log.jsonl found (expected one of {list(STAGES)})")
    fig, axes = plt.subplots(len(logs), 2, figsize=(11, 3.2 * len(logs)), squeeze=False)
    for row, (stage, path) in enumerate(logs):
        steps, epochs = read_log(path)
        ax = axes[row][0]
        keys = sorted({k for r in steps for k, v in r.items()
                       if k not in _SKIP and isinstance(v, (int, float))})
        for key in keys:
            pts = [(r["step"], r[key]) for r in steps if key in r]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], label=key, lw=1)
        ax.set_title(f"{stage}: training losses")
        ax.set_xlabel("step")
        if keys and all(r[k] > 0 for r in steps for k in keys if k in r):
            ax.set_yscale("log")
        ax.legend(fontsize=7)
        ax = axes[row][1]
        ax.plot([r["epoch"] for r in epochs], [r["val"] for r in epochs], marker=".", lw=1)
        best = [r for r in epochs if r.get("best")]
        if best:
            ax.scatter([best[-1]["epoch"]], [best[-1]["val"]], color="red", zorder=3,
                       label=f"best (epoch {best[-1]['epoch']})")
            ax.legend(fontsize=7)
        ax.set_title(f"{stage}: validation loss")
        ax.set_xlabel("epoch")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out)  # atomic: a half-written PNG never replaces a good one
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="run folder written by danceanyway train")
    parser.add_argument("--out", type=Path, default=None, help="PNG path (default RUN/losses.png)")
    args = parser.parse_args(argv)
    out = plot_run(args.run, args.out or args.run / "losses.png")
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
