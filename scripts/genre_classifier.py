"""Train the motion genre classifier on the real training clips of Dance with Melody and the
AIST++ MotionMind export, and measure it on their real held-out clips (the ceiling of genre
accuracy; docs/results.md, "Genre accuracy").

Usage::

    .venv/bin/python scripts/genre_classifier.py --dwm ../shared/datasets/dance-with-melody \\
        --motionmind ../shared/datasets/aist-motionmind/clips --out runs/genre
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from danceanyway.data.dwm import DwmDataset
from danceanyway.data.motionmind import MotionMindDataset
from danceanyway.metrics.genre import GenreClassifier, genre_accuracy, plot_confusion
from danceanyway.motion import motion_bones, read_motion
from danceanyway.motion.formats.dwm import DWM_GENRES, genre_of
from danceanyway.skeleton import SMPL_FPS, bones_to_joints


def clips(dwm: Path, motionmind: Path) -> dict[str, list[tuple[str, str, object]]]:
    """split -> [(name, genre, joints at 60 fps)] over both datasets."""
    out: dict[str, list] = {"train": [], "val": [], "test": []}
    dance = DwmDataset(dwm)
    for split in out:
        for seq in dance.sequences(split):
            bones, root = motion_bones(read_motion(dwm / seq), fps=SMPL_FPS)
            out[split].append((seq, DWM_GENRES[genre_of(seq)], bones_to_joints(bones, root)))
    with tempfile.TemporaryDirectory() as music:
        street = MotionMindDataset(motionmind, music)
        for split in out:
            for seq in street.sequences(split):
                out[split].append((seq, street.genre(seq), street.joints(seq)))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, type=Path)
    parser.add_argument("--motionmind", required=True, type=Path)
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args()
    data = clips(args.dwm, args.motionmind)
    train = data["train"]
    classifier = GenreClassifier.fit([c[2] for c in train], [c[1] for c in train])
    held = data["val"] + data["test"]
    args.out.mkdir(parents=True, exist_ok=True)
    classifier.save(args.out / "genre_classifier.npz")
    train_acc, _ = genre_accuracy(classifier, [c[2] for c in train], [c[1] for c in train])
    acc, confusion = genre_accuracy(classifier, [c[2] for c in held], [c[1] for c in held])
    plot_confusion(args.out / "confusion_real.png", confusion, classifier.classes,
                   title=f"real held-out clips: {acc:.2f} of {len(held)}")
    per_genre = {g: int(confusion[i, i]) for i, g in enumerate(classifier.classes)}
    totals = {g: int(confusion[i].sum()) for i, g in enumerate(classifier.classes)}
    print(f"train clips {len(train)} (accuracy {train_acc:.2f}); held-out clips {len(held)}: accuracy {acc:.3f} "
          f"(chance {1 / len(classifier.classes):.3f})")
    print("| genre | held-out clips | correct |\n|---|---:|---:|")
    for g in classifier.classes:
        print(f"| {g} | {totals[g]} | {per_genre[g]} |")
    (args.out / "genre_real.json").write_text(json.dumps(
        {"accuracy": acc, "train_accuracy": train_acc, "held_out": len(held), "classes": list(classifier.classes),
         "confusion": confusion.tolist()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
