"""The protocol's set measures of the dances without ``--genre`` over many seeds, not one.

``dwm_targets.py`` scores the seed-0 dances: one set of 6 test songs (3 validation songs).
MD_k and FID of so few dances move with the seed's draws alone (which bank window opens each
dance, the noise, the clock phase), so this script dances the same 30 s windows with seeds
``0 .. N-1`` and gives, per seed, FID_k, FID_g, MD_k and MD_g (the protocol's
``motion_scores`` / ``aggregate_scores``, against the same reference set as ``dwm_targets.py``:
the first 30 s of all 36 real dances; no BAS) and the dances' **roam**: the pelvis' mean
distance from where it started (``metrics.choreography.roam``; the kinetic features' 24
"energy expenditure" entries follow it: the script prints their correlation over the 36 real
dances, docs/findings/motion-diversity.md), and MD_k of each block of the kinetic features
alone (horizontal energy / vertical energy / expenditure). Then the mean, median and range
over the seeds, how many seeds meet MD_k >= 0.6x the dancers', and how alike the takes are
(two songs with one seed, with two seeds; one song with two seeds). For each split, the real
dancers' roam, and the roam of the travel ``generate`` draws from their own poses
(``--split train`` with no model: the training dancers only). ``--own-genre`` dances each song in
its own genre instead (a diagnostic: does the genre input change the floor use?).

Usage::

    .venv/bin/python scripts/seed_spread.py --dwm ../shared/datasets/dance-with-melody \\
        --seeds 10 NEW=danceanyway/assets/demo.pt
"""

from __future__ import annotations

import argparse

import numpy as np

from danceanyway.data.dwm import DwmDataset
from danceanyway.metrics import PROTOCOL_FPS, aggregate_scores, motion_scores
from danceanyway.metrics.choreography import roam, take_distance
from danceanyway.metrics.stats import diversity, normalize
from danceanyway.protocol import dwm_window_dances

FPS = PROTOCOL_FPS
MD_TARGET = 0.6


def scored(motions: dict[str, np.ndarray], seconds: float) -> list:
    return [motion_scores(seq, j, music_beats=None, max_seconds=seconds) for seq, j in motions.items()]


def roams(motions: dict[str, np.ndarray], seconds: float) -> np.ndarray:
    return np.array([roam(j[: int(seconds * FPS)]) for j in motions.values()])


def own_travel(joints: np.ndarray, seconds: float) -> float:
    """The roam of the travel ``generate`` draws (``floor.dancer_path``) from a real dancer's own
    poses, at the model's 10 fps: does the travel model, or the poses, set the roam?"""
    from danceanyway.config import AudioConfig
    from danceanyway.floor import dancer_path
    from danceanyway.skeleton import joints_to_bones

    step = FPS // AudioConfig().fps
    j = np.asarray(joints[: int(seconds * FPS)], dtype=np.float64)[::step]
    bones, root = joints_to_bones(j)
    return roam(dancer_path(bones, root)[:, None])  # the path as the pelvis of a one-joint motion


def blocks(reference: list, motions: list) -> str:
    """MD_k of each block of the kinetic features alone: horizontal energy / vertical / expenditure."""
    _, pred = normalize(np.stack([s.kinetic for s in reference]), np.stack([s.kinetic for s in motions]))
    return " / ".join(f"{diversity(pred[:, b::3]):.2f}" for b in range(3))


def takes_line(takes: list[dict[str, np.ndarray]]) -> str:
    """How alike the takes are at the same time (``take_distance``, over the random-pair
    distance): two songs with the same seed, two songs with consecutive seeds, one song with
    consecutive seeds (1: as different as any two frames)."""
    seqs = list(takes[0])
    pairs = [(a, b) for i, a in enumerate(seqs) for b in seqs[i + 1:]]
    same = np.mean([take_distance(t[a], t[b]) for t in takes for a, b in pairs])
    other = [take_distance(t[a], u[b]) for t, u in zip(takes, takes[1:]) for a in seqs for b in seqs if a != b]
    own = [take_distance(t[a], u[a]) for t, u in zip(takes, takes[1:]) for a in seqs]
    if not other:
        return f"two songs, same seed: {same:.2f} of the random-pair distance"
    return (f"two songs, same seed: {same:.2f} of the random-pair distance; two songs, different seeds: "
            f"{np.mean(other):.2f}; one song, two seeds: {np.mean(own):.2f}")


def print_reference(reference: list, dancers: dict[str, np.ndarray], seconds: float) -> None:
    ref_kin, _ = normalize(*(np.stack([s.kinetic for s in reference]),) * 2)
    ref_roam = roams(dancers, seconds)
    print("the 36 real dances: correlation of the mean of each kinetic block with the roam "
          "(horizontal / vertical / expenditure): "
          + " / ".join(f"{np.corrcoef(ref_kin[:, b::3].mean(axis=1), ref_roam)[0, 1]:.2f}" for b in range(3)))


def print_dancers(reference: list, dancers: dict[str, np.ndarray], dataset: DwmDataset, split: str,
                  seconds: float, seeds: int) -> dict:
    """The split's real dancers (of ``dancers``, the reference set's joints, scored as
    ``reference`` in the same order): MD_k (by block), MD_g, roam, and the roam of the travel
    that ``generate`` draws from their own poses; returns their set scores."""
    gt = {seq: dancers[seq] for seq in dataset.sequences(split)}
    by_name = dict(zip(dancers, reference))
    gt_scores = [by_name[seq] for seq in gt]
    real = aggregate_scores(reference, gt_scores)["pred"]  # scored as dwm_targets scores them
    gt_roam = roams(gt, seconds)
    print(f"\nDWM {split} split ({len(gt)} songs x {seconds:g} s, seeds 0-{seeds - 1}, without --genre); "
          f"the dancers: MD_k {real['div_k']:.2f} (by block {blocks(reference, gt_scores)}), "
          f"MD_g {real['div_g']:.2f}, roam {gt_roam.mean():.1f} ± {gt_roam.std():.1f} m "
          f"({', '.join(f'{seq[6:]} {r:.1f}' for seq, r in zip(gt, gt_roam))}); generate's travel from "
          f"their own poses: {', '.join(f'{own_travel(j, seconds):.1f}' for j in gt.values())} m\n")
    return real


def print_model(name: str, loaded, reference: list, real: dict, dataset: DwmDataset, split: str,
                seconds: float, seeds: int, own_genre: bool = False) -> None:
    """One row per seed, then the mean, median and range, the seeds that meet MD_k, and how
    alike the takes are. ``own_genre``: each song danced in its dataset's genre."""
    print(f"| {name}: seed | FID_k | FID_g | MD_k × GT | MD_k by block | MD_g × GT | roam m (songs) |")
    print("|---|---:|---:|---:|---:|---:|---|")
    rows, takes = [], []
    for seed in range(seeds):
        motions = dwm_window_dances(dataset, dataset.sequences(split), loaded, seconds=seconds, seed=seed,
                                    genre=dataset.genre if own_genre else None)
        takes.append({seq: j[: int(seconds * FPS)] for seq, j in motions.items()})
        scores = scored(motions, seconds)
        pred = aggregate_scores(reference, scores)["pred"]
        r = roams(motions, seconds)
        rows.append((pred["fid_k"], pred["fid_g"], pred["div_k"] / real["div_k"], pred["div_g"] / real["div_g"]))
        print(f"| {seed} | {rows[-1][0]:.0f} | {rows[-1][1]:.0f} | {rows[-1][2]:.2f} | "
              f"{blocks(reference, scores)} | {rows[-1][3]:.2f} | "
              f"{r.mean():.1f} ± {r.std():.1f} ({', '.join(f'{x:.1f}' for x in r)}) |", flush=True)
    table = np.array(rows)
    for label, fn in (("mean", np.mean), ("median", np.median), ("min", np.min), ("max", np.max)):
        v = fn(table, axis=0)
        print(f"| {label} | {v[0]:.0f} | {v[1]:.0f} | {v[2]:.2f} | | {v[3]:.2f} | |")
    met = int((table[:, 2] >= MD_TARGET).sum())
    print(f"\n{name}: MD_k >= {MD_TARGET}x the dancers' with {met} of {seeds} seeds; {takes_line(takes)}\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, help="Dance-with-Melody folder")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0 .. N-1 (default 10)")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--split", nargs="+", default=["val", "test"], choices=("train", "val", "test"))
    parser.add_argument("--own-genre", action="store_true",
                        help="dance each song in its own genre (the model's genre input) instead of without one")
    parser.add_argument("models", nargs="*", metavar="NAME=MODEL",
                        help="model files (dancing without --genre); none: the real dancers only")
    args = parser.parse_args()
    import torch

    from danceanyway.dancer import Dancer

    torch.set_num_threads(1)
    dataset = DwmDataset(args.dwm)
    dancers = {seq: dataset.gt_joints(seq) for seq in dataset.names}  # read once: the reference set
    reference = scored(dancers, args.seconds)
    print_reference(reference, dancers, args.seconds)
    models = [(name, Dancer(path, "cpu")) for name, path in (m.split("=", 1) for m in args.models)]
    for split in args.split:
        real = print_dancers(reference, dancers, dataset, split, args.seconds, args.seeds)
        for name, loaded in models:
            print_model(name, loaded, reference, real, dataset, split, args.seconds, args.seeds, args.own_genre)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
