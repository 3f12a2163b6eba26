"""The dance without ``--genre`` on more windows than ``dwm_targets.py`` takes, and inference-only
variants of the genre networks' "no genre" input.

``dwm_targets.py --split val`` scores one 30 s window of each of the 3 validation songs, and
its FID_g swings five-fold between two epochs of one run. This script dances each validation
song from 3 starts (0, 7 and 14 s after the dancer's start in the song) with seeds 0 and 1: 18
dances of 30 s, scored with the protocol (``motion_scores``, ``aggregate_scores``) against the
same reference set as ``dwm_targets.py`` (the first 30 s of all 36 real dances). It also gives
the share of frames with the right and the left wrist above the neck (real waltz: 0.01-0.06
right, 0.66-0.85 left; docs/findings/genre-fidelity.md).

Rows: every ``NAME=MODEL`` given (a file with no-genre networks dances with them), and for the
first file, variants of its genre networks fed "no genre" (weights changed in memory only):

- ``slot``: the genre networks' own "no genre" slot;
- ``push``: the ballroom genres' and the slot's vectors pushed once more their distance away
  from the street genres' mean (every genre vector and FiLM table);
- ``ballroom-mean``: the slot replaced by the mean of the four ballroom genres' vectors;
- ``zero``: the slot set to zero (the networks as they were before the genre input).

Usage::

    .venv/bin/python scripts/diagnose_no_genre.py --dwm ../shared/datasets/dance-with-melody \\
        BUNDLED=danceanyway/assets/demo.pt TODAY=runs/today_main.pt
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from danceanyway.data.dwm import DwmDataset  # noqa: E402
from danceanyway.genres import AUTO, GENRES, genre_index  # noqa: E402
from danceanyway.metrics import BeatCache, aggregate_scores, motion_scores  # noqa: E402
from danceanyway.protocol import dwm_window_dances, gt_joints  # noqa: E402

STARTS = (0.0, 7.0, 14.0)
SEEDS = (0, 1)
SECONDS = 30.0
BALLROOM = [genre_index(g) for g in ("cha-cha", "rumba", "tango", "waltz")]
STREET = [i for i in range(len(GENRES)) if i not in BALLROOM]
VARIANTS = ("slot", "push", "ballroom-mean", "zero")
NECK, LEFT_WRIST, RIGHT_WRIST = 12, 20, 21


def genre_tables(model) -> list:
    """Every genre vector table of ``model`` (BPS, RPS and their FiLMs, D): (genres + 1, dim)."""
    return [p for name, p in model.named_parameters() if ".genre" in f".{name}" and name.endswith("table.weight")]


def variant(loaded, name: str):
    """``loaded``'s genre networks, their "no genre" input changed as :data:`VARIANTS` says."""
    import torch

    model = copy.deepcopy(loaded.model)
    with torch.no_grad():
        for w in genre_tables(model):
            if name == "push":
                rows = BALLROOM + [AUTO]
                w[rows] += w[rows] - w[STREET].mean(0)
            elif name == "ballroom-mean":
                w[AUTO] = w[BALLROOM].mean(0)
            elif name == "zero":
                w[AUTO] = 0.0
    return dataclasses.replace(loaded, model=model, no_genre_model=None)


def wrists_up(joints: np.ndarray) -> tuple[float, float]:
    """Share of frames with the right and the left wrist above the neck."""
    neck = joints[:, NECK, 1]
    return float((joints[:, RIGHT_WRIST, 1] > neck).mean()), float((joints[:, LEFT_WRIST, 1] > neck).mean())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, help="Dance-with-Melody folder")
    parser.add_argument("models", nargs="+", metavar="NAME=MODEL")
    args = parser.parse_args()

    import torch

    from danceanyway.model_file import load_model

    torch.set_num_threads(1)
    dataset = DwmDataset(args.dwm)
    beats = BeatCache()

    def score(seq, joints, start):
        return motion_scores(seq, joints, music_beats=beats(dataset.music_path(seq), start), max_seconds=SECONDS)

    reference = [score(seq, gt_joints(dataset, seq), dataset.music_start(seq)) for seq in dataset.names]
    rows = []
    for index, item in enumerate(args.models):
        name, _, path = item.partition("=")
        loaded = load_model(path, device="cpu")
        rows.append((name, loaded))
        if index == 0 and loaded.model.cfg.genres > 0:
            rows += [(f"{name} genre networks, {v}", variant(loaded, v)) for v in VARIANTS]
    print("| dances without --genre (val: 3 songs x 3 starts x 2 seeds) | FID_k | FID_g | MD_k | MD_g "
          "| right wrist up | left wrist up |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, loaded in rows:
        scores, up = [], []
        for offset in STARTS:
            for seed in SEEDS:
                dances = dwm_window_dances(dataset, dataset.sequences("val"), loaded, seconds=SECONDS,
                                           seed=seed, shift=offset)
                for seq, joints in dances.items():
                    scores.append(score(seq, joints, dataset.music_start(seq) + offset))
                    up.append(wrists_up(joints))
        agg = aggregate_scores(reference, scores)["pred"]
        right, left = np.mean(up, axis=0)
        print(f"| {name} | {agg['fid_k']:.0f} | {agg['fid_g']:.0f} | {agg['div_k']:.2f} | {agg['div_g']:.2f} "
              f"| {right:.2f} | {left:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
