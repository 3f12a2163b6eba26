"""Why do generated dances read as another genre? Dance every song in every genre and look closer.

Each song of the split is danced for ``--seconds`` in all 14 genres (``generate --genre``, seed 0,
60 fps), as ``scripts/genre_targets.py`` does, and the bundled genre classifier
(``danceanyway.metrics.genre``) names each dance and each of its 5 s windows. Per model and
variant it prints:

- **acc**: the share of dances named as the genre asked for (the genre target's measure);
- **first window / later windows**: the same share over single windows, the first one (which
  holds the seed bank's 2 s of a real dance of the genre) against all later ones (only the
  model's own motion);
- **most seen**: the class the classifier names most often, and its share of all dances;
- **body spread**: the standard deviation over genres of the mean body speed (m/s), how much
  the genre changes the dance at all.

The variants change where the genre reaches the networks, at inference only:

- ``all``: as generated (every genre input);
- ``bps``: only BPS gets the genre (RPS gets "no genre"); ``rps``: only RPS gets it;
- ``strength=S``: every genre vector pushed ``S`` times as far from the "no genre" vector
  (``e_auto + S (e_genre - e_auto)``, the guidance of classifier-free diffusion, applied to the
  embedding: no extra cost).

Usage::

    .venv/bin/python scripts/diagnose_genre.py --dwm ../shared/datasets/dance-with-melody \\
        MODEL=danceanyway/assets/demo.pt [--split val] [--variants all bps rps strength=2]
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from danceanyway.data.dwm import DwmDataset  # noqa: E402
from danceanyway.genres import GENRES  # noqa: E402
from danceanyway.metrics import PROTOCOL_FPS  # noqa: E402
from danceanyway.metrics.choreography import body_speed  # noqa: E402
from danceanyway.metrics.genre import bundled_classifier  # noqa: E402

FPS = PROTOCOL_FPS
#: Where the genre reaches the networks (module docstring); ``strength=S`` gives every input.
PLACES = ("all", "bps", "rps")


@contextlib.contextmanager
def variant(loaded, name: str):
    """Patch the genre vectors of ``loaded`` for one variant (module docstring)."""
    from danceanyway.models import encoders

    original = encoders.GenreEmbedding.forward
    net = loaded.model
    bps = [net.bps.genre]
    rps = [m for n, m in net.rps.named_modules() if isinstance(m, encoders.GenreEmbedding)]
    strength = float(name.split("=")[1]) if name.startswith("strength=") else 1.0
    keep = {"bps": bps, "rps": rps}.get(name, bps + rps)

    def forward(self, genre, batch):
        asked = original(self, genre if any(self is k for k in keep) else None, batch)
        if strength == 1.0:
            return asked
        auto = original(self, None, batch)
        return auto + strength * (asked - auto)

    encoders.GenreEmbedding.forward = forward
    try:
        yield
    finally:
        encoders.GenreEmbedding.forward = original


def diagnose(loaded, dataset: DwmDataset, songs: list[str], seconds: float, name: str, classifier) -> dict:
    from danceanyway.dancer import generate

    hits, first, later, seen, speeds = [], [], [], Counter(), {}
    with variant(loaded, name):
        for genre in GENRES:
            for seq in songs:
                start = dataset.music_start(seq)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    joints = generate(dataset.music_path(seq), model=loaded, start=start, end=start + seconds,
                                      fps=FPS, seed=0, genre=genre).joints
                log_p = classifier.window_log_probabilities(joints, fps=FPS)  # the dance's class: best mean
                named = classifier.classes[int(np.argmax(log_p.mean(0)))]
                per_window = [classifier.classes[i] for i in log_p.argmax(1)]
                hits.append(named == genre)
                seen[named] += 1
                first.append(per_window[0] == genre)
                later.extend(c == genre for c in per_window[1:])
                speeds.setdefault(genre, []).append(body_speed(joints, fps=FPS))
    top, count = seen.most_common(1)[0]
    return {"acc": float(np.mean(hits)), "first": float(np.mean(first)), "later": float(np.mean(later)),
            "top": top, "top_share": count / len(hits),
            "spread": float(np.std([np.mean(v) for v in speeds.values()]))}


def main() -> int:
    import torch

    from danceanyway.model_file import load_model

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, type=Path, help="the Dance-with-Melody folder")
    parser.add_argument("models", nargs="+", metavar="NAME=MODEL.pt", help="models with genres, by name")
    parser.add_argument("--split", default="val", choices=("train", "val", "test"))
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--variants", nargs="+", default=["all", "bps", "rps", "strength=2", "strength=3"])
    args = parser.parse_args()
    for name in args.variants:
        if name not in PLACES and not name.startswith("strength="):
            parser.error(f"--variants: {name!r} is not one of {', '.join(PLACES)} or strength=S")
    torch.set_num_threads(1)
    dataset = DwmDataset(args.dwm)
    songs = dataset.sequences(args.split)
    classifier = bundled_classifier()
    print(f"DWM {args.split} split ({len(songs)} songs x {len(GENRES)} genres x {args.seconds:g} s, seed 0)\n")
    print("| model | variant | acc | first window | later windows | most seen | body spread m/s |")
    print("|---|---|---:|---:|---:|---|---:|")
    for spec in args.models:
        label, _, path = spec.partition("=")
        loaded = load_model(path, device="cpu")
        for name in args.variants:
            r = diagnose(loaded, dataset, songs, args.seconds, name, classifier)
            print(f"| {label} | {name} | {r['acc']:.3f} | {r['first']:.3f} | {r['later']:.3f} | "
                  f"{r['top']} ({r['top_share']:.2f}) | {r['spread']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
