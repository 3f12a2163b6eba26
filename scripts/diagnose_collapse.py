"""Where does a model lose its motion? Per-stage speed ratios and noise sensitivity on a cache.

For the clips of one split of a prepared cache, with each model file given:

- ``bps``: mean change between consecutive beat poses (from the last seed beat on), BPS output
  over ground truth;
- ``rps(bps)``: mean bone speed of the repletion frames (after the 2 s seed), RPS fed BPS's
  beat poses, over ground truth: what ``generate`` does in one window;
- ``rps(gt)``: the same with the ground-truth beat poses: RPS alone;
- ``rps(train mode)``: ``rps(bps)`` with dropout active, as the training losses see it;
- ``noise``: mean distance between two RPS outputs that differ only in the noise input, over
  the ground truth's mean bone speed (0: the noise is ignored).

Usage::

    .venv/bin/python scripts/diagnose_collapse.py --data runs/dwm_cache --split val \\
        OLD=danceanyway/assets/demo.pt NEW=runs/dance/model.pt
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from danceanyway.data import ClipDataset  # noqa: E402
from danceanyway.model_file import load_model  # noqa: E402
from danceanyway.training.stages import gather_beats  # noqa: E402


def speed(bones: torch.Tensor) -> torch.Tensor:
    """Mean norm of the frame-to-frame change of unit bone directions, (b, t, k, 3) -> ()."""
    return bones.diff(dim=1).norm(dim=-1).mean()


@torch.no_grad()
def measure(model_path: str, data: str, split: str, max_clips: int, seed: int) -> dict[str, float]:
    loaded = load_model(model_path, device="cpu").networks_for(None)  # the networks of a dance without --genre
    model, clip = loaded.model, loaded.clip_config
    dataset = ClipDataset(data, split, clip=clip)
    rng = np.random.default_rng(seed)
    pick = rng.permutation(len(dataset))[:max_clips]
    batch = torch.utils.data.default_collate([dataset[int(i)] for i in pick])
    bones, ts = batch["bones"], clip.seed_frames
    gt_beats = gather_beats(bones, batch["beat_frames"])
    seed_mask, beat_mask = batch["seed_beat_mask"], batch["beat_mask"]
    keep = seed_mask[:, :, None, None]
    no_bps = loaded.ablation == "no-bps"
    if no_bps:
        pred_beats, rps_mask = gt_beats * keep, beat_mask & seed_mask
    else:
        pred = model.bps(mfcc=batch["mfcc"], chroma=batch["chroma"], beat_frames=batch["beat_frames"],
                         beat_mask=beat_mask, seed_beat_mask=seed_mask, beat_bones=gt_beats)
        pred_beats, rps_mask = torch.where(keep, gt_beats, pred), beat_mask
    out: dict[str, float] = {}
    if not no_bps:
        m = beat_mask[:, 1:] & beat_mask[:, :-1] & ~seed_mask[:, 1:]
        step = lambda x: x.diff(dim=1).norm(dim=-1).mean(-1)  # noqa: E731  (b, B-1)
        out["bps"] = float((step(pred_beats) * m).sum() / (step(gt_beats) * m).sum())

    def rps(beats: torch.Tensor, mask: torch.Tensor, noise_seed: int) -> torch.Tensor:
        gen = torch.Generator().manual_seed(noise_seed)
        fake, _ = model.rps(mfcc=batch["mfcc"], chroma=batch["chroma"], seed_bones=bones[:, :ts],
                            beat_bones=beats, beat_frames=batch["beat_frames"], beat_mask=mask,
                            generator=gen)
        return fake

    gt_speed = float(speed(bones[:, ts - 1:]))
    a = rps(pred_beats, rps_mask, 1)
    out["rps(bps)"] = float(speed(a[:, ts - 1:])) / gt_speed
    if not no_bps:
        out["rps(gt)"] = float(speed(rps(gt_beats, beat_mask, 1)[:, ts - 1:])) / gt_speed
    model.rps.train()
    out["rps(train mode)"] = float(speed(rps(pred_beats, rps_mask, 1)[:, ts - 1:])) / gt_speed
    model.rps.eval()
    b = rps(pred_beats, rps_mask, 2)
    out["noise"] = float((a[:, ts:] - b[:, ts:]).norm(dim=-1).mean()) / gt_speed
    out["gt speed"] = gt_speed
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", required=True, help="cache folder (danceanyway prepare)")
    parser.add_argument("--split", default="val")
    parser.add_argument("--clips", type=int, default=256, help="clips drawn from the split")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("models", nargs="+", metavar="NAME=MODEL", help="model files to compare")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for item in args.models:
        name, _, path = item.partition("=")
        rows.append((name, measure(path or name, args.data, args.split, args.clips, args.seed)))
    keys = ["bps", "rps(bps)", "rps(gt)", "rps(train mode)", "noise", "gt speed"]
    print("| model | " + " | ".join(keys) + " |")
    print("|---|" + "---:|" * len(keys))
    for name, r in rows:
        print(f"| {name} | " + " | ".join(f"{r[k]:.3f}" if k in r else "–" for k in keys) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
