"""The genre targets of a model: every Dance-with-Melody test song danced in all 14 genres.

For each test song, the model dances the 30 s that the real dancer danced (from the capture's
start in the song), seed 0, once per genre of ``danceanyway.genres`` (``generate --genre``),
at 60 fps. Then:

- **genre accuracy**: the share of these dances that the motion genre classifier
  (``danceanyway.metrics.genre``, trained on the real training clips of both datasets) names
  as the genre asked for, with its confusion matrix (``confusion_generated.png``); the ceiling
  is the classifier's accuracy on the real held-out clips (``scripts/genre_classifier.py``);
- **per genre**: the mean body speed (joints relative to the pelvis) against that genre's real
  held-out clips; FID_k and FID_g of the genre's dances against its real held-out clips (the
  features normalised by the statistics of all real held-out clips of both datasets); BAS of
  the dances against their songs' beats, and of the real clips against theirs (street clips:
  the beats of their synthesised tracks).

It prints the tables, writes ``genre_targets.json``, the confusion matrix and a filmstrip of
one song danced in four genres (``filmstrip_genres.png``) with their pelvis paths
(``paths_genres.png``).

Usage::

    .venv/bin/python scripts/genre_targets.py --dwm ../shared/datasets/dance-with-melody \\
        --motionmind ../shared/datasets/aist-motionmind/clips --model danceanyway/assets/demo.pt \\
        --classifier runs/genre/genre_classifier.npz --out runs/genre_targets
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from danceanyway.data.dwm import DwmDataset
from danceanyway.data.motionmind import MotionMindDataset
from danceanyway.genres import GENRES
from danceanyway.metrics import PROTOCOL_FPS, BeatCache, motion_scores
from danceanyway.metrics.choreography import body_speed, floor_speed
from danceanyway.metrics.genre import GenreClassifier, genre_accuracy, plot_confusion
from danceanyway.protocol import dwm_window_dances

FPS = PROTOCOL_FPS
#: The filmstrip's genres: two street, two ballroom, as different as they come.
STRIP_GENRES = ("krump", "ballet-jazz", "waltz", "cha-cha")


def generated(model: Path, dataset: DwmDataset, tests: list[str], seconds: float,
              cache: Path) -> dict[str, dict[str, np.ndarray]]:
    """``dances[genre][seq]``, kept in ``cache`` by the model file's sha256 (not by the inference
    code: after a change to inference, use a new ``--out``)."""
    import torch

    from danceanyway.dancer import Dancer

    torch.set_num_threads(1)
    sha = hashlib.sha256(model.read_bytes()).hexdigest()[:16]
    loaded, out = None, {}
    for genre in GENRES:
        kept = cache / f"{sha}_{seconds:g}s_{genre}.npz"
        if kept.exists():
            with np.load(kept) as npz:
                out[genre] = {seq: npz[seq] for seq in tests}
            continue
        loaded = loaded or Dancer(model, "cpu")
        dances = dwm_window_dances(dataset, tests, loaded, seconds=seconds, seed=0, genre=genre)
        cache.mkdir(parents=True, exist_ok=True)
        np.savez(kept, **dances)
        out[genre] = dances
        print(f"  {genre} done", file=sys.stderr)
    return out


def real_clips(dwm: DwmDataset, street: MotionMindDataset, beats: BeatCache
               ) -> dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]]:
    """genre -> {"held": [...], "all": [...]} of (joints at 60 fps, music beats) of the real clips:
    the val and test clips, and every clip (a genre with fewer than 2 held-out clips is measured
    against all of its clips, which the table marks)."""
    out: dict[str, dict[str, list]] = {g: {"held": [], "all": []} for g in GENRES}
    for split in ("train", "val", "test"):
        for data in (dwm, street):
            for seq in data.sequences(split):
                joints = dwm.gt_joints(seq) if data is dwm else street.joints(seq)
                beat = beats(data.music_path(seq), data.music_start(seq))
                out[data.genre(seq)]["all"].append((joints, beat))
                if split != "train":
                    out[data.genre(seq)]["held"].append((joints, beat))
    return out


def per_genre(dances: dict[str, dict[str, np.ndarray]], real: dict[str, dict[str, list]],
              dwm: DwmDataset, beats: BeatCache, seconds: float) -> dict[str, dict[str, float | None]]:
    """Body speed, FID and BAS of every genre's dances against its real held-out clips."""
    def scores(items: list[tuple[str, np.ndarray, np.ndarray]]) -> list:
        return [motion_scores(name, j, music_beats=b, max_seconds=seconds) for name, j, b in items]

    reference = scores([(f"real{i}", j, b) for clips in real.values() for i, (j, b) in enumerate(clips["held"])])
    table = {}
    for genre in GENRES:
        ours = scores([(seq, j, beats(dwm.music_path(seq), dwm.music_start(seq))) for seq, j in dances[genre].items()])
        which = "held" if len(real[genre]["held"]) >= 2 else "all"
        theirs = [(j, b) for j, b in real[genre][which]]
        theirs_scores = scores([(f"{genre}{i}", j, b) for i, (j, b) in enumerate(theirs)])
        # FID needs two motions a side: tango has one sequence in all (measured as "–")
        fid_k, fid_g = _fid_against(reference, theirs_scores, ours) if len(theirs) >= 2 else (None, None)
        speed = float(np.mean([body_speed(j, fps=FPS) for j in dances[genre].values()]))
        real_speed = float(np.mean([body_speed(j, fps=FPS) for j, _ in theirs]))
        floor = float(np.mean([floor_speed(j, fps=FPS) for j in dances[genre].values()]))
        table[genre] = {"speed": speed, "real_speed": real_speed, "speed_ratio": speed / real_speed, "floor": floor,
                        "fid_k": fid_k, "fid_g": fid_g, "bas": _mean(s.bas for s in ours),
                        "real_bas": _mean(s.bas for s in theirs_scores), "real_clips": len(theirs),
                        "real_set": which}
    return table


def _num(value: float | None) -> str:
    return "–" if value is None else f"{value:.0f}"


def _mean(values) -> float:
    values = [v for v in values if np.isfinite(v)]
    return float(np.mean(values)) if values else float("nan")


def _fid_against(reference: list, real: list, ours: list) -> tuple[float, float]:
    """FID_k and FID_g of ``ours`` against ``real``, features z-normalised by ``reference``'s
    statistics (as ``dwm_targets`` normalises by its reference set: a genre's few clips alone
    leave features with no spread)."""
    from danceanyway.metrics.stats import fid, normalize

    out = []
    for key in ("kinetic", "geometric"):
        ref = np.stack([getattr(s, key) for s in reference])
        _, a = normalize(ref, np.stack([getattr(s, key) for s in real]))
        _, b = normalize(ref, np.stack([getattr(s, key) for s in ours]))
        out.append(fid(a, b))
    return out[0], out[1]


def plot_paths(path: Path, song: str, dances: dict[str, np.ndarray]) -> None:
    """The pelvis on the floor (x, z) over the 30 s, one line per genre."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5), dpi=110)
    for genre, joints in dances.items():
        ax.plot(joints[:, 0, 0] - joints[0, 0, 0], joints[:, 0, 2] - joints[0, 0, 2], label=genre, lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"{song}, 30 s: the pelvis on the floor", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, type=Path)
    parser.add_argument("--motionmind", required=True, type=Path)
    parser.add_argument("--model", required=True, type=Path)
    parser.add_argument("--classifier", required=True, type=Path, help="genre_classifier.npz (scripts/genre_classifier.py)")
    parser.add_argument("--ceiling", type=float, default=None,
                        help="the classifier's accuracy on real held-out clips (default: genre_real.json beside it)")
    parser.add_argument("--street-music", type=Path, default=None,
                        help="the street clips' synthesised tracks (CACHE/motionmind_music of a prepared cache; "
                             "default: synthesised into a temporary folder)")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args()
    dwm = DwmDataset(args.dwm)
    tests = dwm.sequences("test")
    classifier = GenreClassifier.load(args.classifier)
    ceiling = args.ceiling
    if ceiling is None:
        ceiling = json.loads((args.classifier.parent / "genre_real.json").read_text())["accuracy"]
    args.out.mkdir(parents=True, exist_ok=True)
    dances = generated(args.model, dwm, tests, args.seconds, args.out / "cache")
    motions = [j for g in GENRES for j in dances[g].values()]
    asked = [g for g in GENRES for _ in dances[g]]
    accuracy, confusion = genre_accuracy(classifier, motions, asked)
    order = [classifier.classes.index(g) for g in GENRES]
    confusion = confusion[np.ix_(order, order)]
    plot_confusion(args.out / "confusion_generated.png", confusion, GENRES,
                   title=f"{len(tests)} test songs x 14 genres: {accuracy:.2f} classified as asked")
    beats = BeatCache()
    with tempfile.TemporaryDirectory() as music:
        street = MotionMindDataset(args.motionmind, args.street_music or music)
        real = real_clips(dwm, street, beats)
        table = per_genre(dances, real, dwm, beats, args.seconds)
    for i, genre in enumerate(GENRES):
        table[genre]["classified"] = int(confusion[i, i])
        table[genre]["dances"] = int(confusion[i].sum())
    in_band = sum(0.7 <= r["speed_ratio"] <= 1.3 for r in table.values())
    print(f"genre accuracy {accuracy:.3f} over {len(motions)} dances (ceiling, real held-out clips: {ceiling:.3f}; "
          f"{accuracy / ceiling:.2f}x; chance {1 / len(GENRES):.3f})")
    print(f"targets: >= 0.7x ceiling and >= 0.35: {'met' if accuracy >= max(0.7 * ceiling, 0.35) else 'NOT met'}; "
          f"body speed 0.7-1.3x in {in_band} of 14 genres (>= 12: {'met' if in_band >= 12 else 'NOT met'})\n")
    print("| genre | classified as asked | body speed m/s (real) | ratio | FID_k | FID_g | BAS (real) | "
          "floor m/s | real clips |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for g, r in table.items():
        print(f"| {g} | {r['classified']}/{r['dances']} | {r['speed']:.2f} ({r['real_speed']:.2f}) | "
              f"{r['speed_ratio']:.2f} | {_num(r['fid_k'])} | {_num(r['fid_g'])} | "
              f"{r['bas']:.3f} ({r['real_bas']:.3f}) | {r['floor']:.2f} | "
              f"{r['real_clips']}{'' if r['real_set'] == 'held' else ' (all)'} |")
    (args.out / "genre_targets.json").write_text(json.dumps(
        {"model": str(args.model), "accuracy": accuracy, "ceiling": ceiling, "speed_in_band": in_band,
         "genres": list(GENRES), "confusion": confusion.tolist(), "per_genre": table}, indent=1))
    from danceanyway.export.video import render_filmstrip

    song = tests[0]
    strip = [(f"{song}\n{g}", dances[g][song]) for g in STRIP_GENRES]
    render_filmstrip(args.out / "filmstrip_genres.png", strip, fps=FPS,
                     times=[2.5 * i for i in range(12)] + [29.5], overwrite=True)
    plot_paths(args.out / "paths_genres.png", song, {g: dances[g][song] for g in STRIP_GENRES})
    print(f"\nwrote {args.out / 'genre_targets.json'}, confusion_generated.png and filmstrip_genres.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
