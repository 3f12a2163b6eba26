"""The targets of the bundled model, measured on the Dance-with-Melody test split in one run.

For every sequence of the split, each model dances the 30 s of the song that the real dancer
danced (from the capture's start in the song) with ``--seed 0`` and ``--seed 1``, seeded from
the model file's seed bank (``generate``'s default), at 60 fps, and once more with seed 0 from
half a window (2.5 s) later in the song. Each row is compared with the real dancers of the same
30 s (the choreography measures are ``danceanyway.metrics.choreography``'s):

- rep 5 s, rep 10 s: the pose at t against the pose 5 s (the window step) and 10 s later, over
  the random-pair distance of the same dance (a loop scores near 0, real dancers near 1);
- seeds: seed 0 against seed 1 at the same time, over the random-pair distance;
- shift: seed 0 against the song started 2.5 s later, at the same position in the window
  (near 0: the window clock, not the music, sets the pose);
- floor: the pelvis' horizontal speed (m/s); travel: the largest distance from the start over
  a 10-minute song (the split's songs one after the other; real dancers: over their capture);
- speed: mean joint speed relative to the pelvis (m/s), and its ratio to the ground truth;
- last/first: speed in the last 10 s over the first 10 s (chaining must not die out);
- MD_k, MD_g, FID_k, FID_g, BAS: the protocol's (``danceanyway.protocol``) over these 30 s
  windows, against the reference set of ``evaluate --dwm`` (the first 30 s of all 36 real
  dances), whose statistics normalise the features; the Ground Truth row is the 6 real test
  dances scored the same way (its FID is the floor: real dancers against real dancers);
- a music-agnostic baseline: 30 s of a random real *training* sequence for each test song.

The protocol's measures (speed, MD, FID, BAS) score the seed-0 dances.

It prints a markdown table with a check of every target, writes the numbers as JSON, and
writes a filmstrip PNG of ground truth vs the first model for two test songs.

Every row is danced with the inference of the checkout whose package is imported. A row that
needs another checkout's inference (a TODAY row: main before a change) is danced by that
checkout's own script, in a worktree of it, into the same ``--out``: its dances are kept under
``--out/dances/<model sha>_*``, and this run reads them back instead of dancing that model
with this inference::

    git worktree add ../today <commit>
    PYTHONPATH=../today .venv/bin/python ../today/scripts/dwm_targets.py --dwm DIR TODAY=<its model> --out runs/t
    .venv/bin/python scripts/dwm_targets.py --dwm DIR NEW=danceanyway/assets/demo.pt TODAY=<its model> --out runs/t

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

from danceanyway.data.dwm import DwmDataset
from danceanyway.metrics import PROTOCOL_FPS, BeatCache, aggregate_scores, motion_scores
from danceanyway.metrics.choreography import body_speed, floor_speed, lag_repetition, max_travel, take_distance
from danceanyway.protocol import dwm_window_dances

FPS = PROTOCOL_FPS


#: The dances of every model: seed 0, seed 1, and seed 0 from half a window later in the song.
SHIFT = 2.5
VARIANTS = {"seed0": (0, 0.0), "seed1": (1, 0.0), "shift": (0, SHIFT)}
LONG_MINUTES = 10.0


def _sha(path: str) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def parse_row(text: str) -> tuple[str, str, str | None]:
    """``NAME=MODEL`` or ``NAME=MODEL@GENRE``: the row's name, model file and ``--genre`` (a
    genre name, ``own`` for each song's own Dance-with-Melody genre, or None: no ``--genre``)."""
    name, _, spec = text.partition("=")
    path, _, genre = spec.partition("@")
    if not name or not path:
        raise SystemExit(f"dwm_targets.py: {text!r} is not NAME=MODEL or NAME=MODEL@GENRE")
    return name, path, genre or None


def row_genre(genre: str | None, dataset: DwmDataset, seq: str) -> str | None:
    """The ``genre=`` of ``seq``'s dance in a row danced with ``genre`` (see :func:`parse_row`)."""
    return dataset.genre(seq) if genre == "own" else genre


def cached(cache: Path, path: str, genre: str | None, what: str) -> Path:
    """Where a row's dances (``what``) are kept: keyed by the model file's sha256 and the row's genre,
    not by the inference code: after a change to inference, use a new ``--out``."""
    return cache / f"{_sha(path)}{'' if genre is None else '_' + genre}_{what}"


def generate_rows(models: list[tuple[str, str, str | None]], dataset: DwmDataset, tests: list[str],
                  seconds: float, cache: Path) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    """``rows[model][variant][seq]``: each model's dances of :data:`VARIANTS`; kept in ``cache``
    (keyed by the model file's sha256, the row's genre, seconds and variant) so a rerun only
    scores again."""
    import torch

    from danceanyway.dancer import Dancer

    torch.set_num_threads(1)
    out: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for name, path, genre in models:
        out[name] = {}
        loaded = None
        for variant, (seed, shift) in VARIANTS.items():
            kept = cached(cache, path, genre, f"{seconds:g}s_{variant}.npz")
            if kept.exists():
                with np.load(kept) as npz:
                    out[name][variant] = {seq: npz[seq] for seq in tests}
                continue
            loaded = loaded or Dancer(path, "cpu")
            dances = dwm_window_dances(dataset, tests, loaded, seconds=seconds, seed=seed, shift=shift,
                                       genre=lambda seq: row_genre(genre, dataset, seq))
            print(f"  {name}: {variant} done", file=sys.stderr)
            cache.mkdir(parents=True, exist_ok=True)
            np.savez(kept, **dances)
            out[name][variant] = dances
    return out


def long_song(dataset: DwmDataset, tests: list[str], cache: Path) -> Path:
    """A :data:`LONG_MINUTES` song: the split's songs, each from its dance's start, one after the other."""
    import soundfile as sf

    from danceanyway.audio import load_audio

    path = cache / f"long_{LONG_MINUTES:g}min.wav"
    if path.exists():
        return path
    rate = 22050
    parts, total = [], 0
    while total < LONG_MINUTES * 60 * rate:
        for seq in tests:
            y = load_audio(dataset.music_path(seq), sample_rate=rate)[int(dataset.music_start(seq) * rate):]
            parts.append(y)
            total += len(y)
    cache.mkdir(parents=True, exist_ok=True)
    sf.write(path, np.concatenate(parts)[: int(LONG_MINUTES * 60 * rate)], rate)
    return path


def long_roots(models: list[tuple[str, str, str | None]], song: Path, cache: Path) -> dict[str, np.ndarray]:
    """Each model's pelvis path (10 fps) over the long song, seed 0, in the row's genre (none for
    ``own``: the long song is several genres' songs); kept in ``cache``."""
    from danceanyway.dancer import Dancer

    out = {}
    for name, path, genre in models:
        genre = None if genre == "own" else genre
        kept = cached(cache, path, genre, "long_root.npy")
        if not kept.exists():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                dance = Dancer(path, "cpu").dance(song, fps=10, seed=0, genre=genre)
            np.save(kept, dance.joints[:, :1])
        out[name] = np.load(kept)
    return out


def random_real(dataset: DwmDataset, tests: list[str], seconds: float, seed: int
                ) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    train = dataset.sequences("train")
    n = int(seconds * FPS)
    out = {}
    for seq in tests:
        joints = dataset.gt_joints(train[int(rng.integers(len(train)))])
        i0 = int(rng.integers(0, max(1, joints.shape[0] - n)))
        out[seq] = joints[i0:i0 + n]
    return out


def choreography(motions: list[dict[str, np.ndarray]]) -> dict[str, float]:
    """Repetition at 5 and 10 s and the pelvis' floor speed, averaged over dances."""
    dances = [j for m in motions for j in m.values()]
    return {"rep5": float(np.mean([lag_repetition(j, fps=FPS, lag=5.0) for j in dances])),
            "rep10": float(np.mean([lag_repetition(j, fps=FPS, lag=10.0) for j in dances])),
            "floor": float(np.mean([floor_speed(j, fps=FPS) for j in dances]))}


def score(rows: dict[str, dict[str, dict[str, np.ndarray]]], gt: dict[str, np.ndarray],
          dataset: DwmDataset, seconds: float, travel: dict[str, float]) -> dict[str, dict[str, float | None]]:
    """Every row against the real dancers of the same windows (``gt``); features are normalised
    with the statistics of the reference set, the first ``seconds`` of all 36 real dances (as
    ``evaluate --dwm`` does): with only the 6 test windows, a geometric feature that happens to
    be constant in them divides by ~0 (std + 1e-10, the reference code's rule) and FID_g / MD_g
    explode for any motion that shows it. The protocol's measures score the seed-0 dances."""
    beats = BeatCache()
    ten = 10 * FPS

    def scores(motions: dict[str, np.ndarray]) -> list:
        return [motion_scores(seq, j, music_beats=beats(dataset.music_path(seq), dataset.music_start(seq)),
                              max_seconds=seconds) for seq, j in motions.items()]

    reference = scores({seq: dataset.gt_joints(seq) for seq in dataset.names})
    table: dict[str, dict[str, float | None]] = {}
    gt_speed = float(np.mean([body_speed(j, fps=FPS) for j in gt.values()]))
    gt_floor = float(np.mean([floor_speed(j, fps=FPS) for j in gt.values()]))
    for name, variants in {"Ground Truth": {"seed0": gt}, **rows}.items():
        motions = variants["seed0"]
        agg = aggregate_scores(reference, scores(motions))
        speed = float(np.mean([body_speed(j, fps=FPS) for j in motions.values()]))
        last_first = float(np.mean([body_speed(j[-ten:], fps=FPS) / max(body_speed(j[:ten], fps=FPS), 1e-9)
                                    for j in motions.values()]))
        row = {"speed": speed, "speed_ratio": speed / gt_speed, "last_first": last_first,
               "div_k": agg["pred"]["div_k"], "div_g": agg["pred"]["div_g"],
               "bas": agg["pred"]["bas"], "fid_k": agg["pred"]["fid_k"], "fid_g": agg["pred"]["fid_g"],
               **choreography([v for k, v in variants.items() if k != "shift"])}
        row["floor_ratio"] = row["floor"] / gt_floor
        for key, other in (("seeds", "seed1"), ("shift", "shift")):
            row[key] = (float(np.mean([take_distance(motions[seq], variants[other][seq]) for seq in motions]))
                        if other in variants else None)
        row["travel"] = travel.get(name)
        table[name] = row
    return table


def checks(table: dict[str, dict[str, float | None]], new: str, old: str | None) -> list[str]:
    g, n = table["Ground Truth"], table[new]
    rep = min(n["rep5"] / g["rep5"], n["rep10"] / g["rep10"])
    lines = [
        ("repetition at 5 s and 10 s >= 0.8x GT", rep >= 0.8,
         f"{n['rep5'] / g['rep5']:.2f}x, {n['rep10'] / g['rep10']:.2f}x"),
        ("two seeds, same time >= 0.6", n["seeds"] >= 0.6, f"{n['seeds']:.2f}"),
        ("started 2.5 s later, same window position >= 0.6", n["shift"] >= 0.6, f"{n['shift']:.2f}"),
        ("pelvis floor speed 0.7-1.3x GT", 0.7 <= n["floor_ratio"] <= 1.3, f"{n['floor_ratio']:.2f}x"),
        ("body speed 0.7-1.3x GT", 0.7 <= n["speed_ratio"] <= 1.3, f"{n['speed_ratio']:.2f}x"),
        (f"travel over {LONG_MINUTES:g} min <= 6 m", n["travel"] is not None and n["travel"] <= 6.0,
         fmt(n["travel"], 1) + " m"),
        ("last 10 s >= 0.7x first 10 s", n["last_first"] >= 0.7, f"{n['last_first']:.2f}"),
        ("MD_k >= 0.6x GT", n["div_k"] >= 0.6 * g["div_k"], f"{n['div_k'] / g['div_k']:.2f}x"),
        ("MD_g >= 0.6x GT", n["div_g"] >= 0.6 * g["div_g"], f"{n['div_g'] / g['div_g']:.2f}x"),
        ("BAS >= 0.9x GT", n["bas"] >= 0.9 * g["bas"], f"{n['bas'] / g['bas']:.2f}x"),
    ]
    if old is not None:
        o = table[old]
        lines += [("FID_k no worse than the old model", n["fid_k"] <= o["fid_k"], f"{n['fid_k']:.0f} vs {o['fid_k']:.0f}"),
                  ("FID_g no worse than the old model", n["fid_g"] <= o["fid_g"], f"{n['fid_g']:.0f} vs {o['fid_g']:.0f}")]
    return [f"| {what} | {value} | {'met' if ok else 'NOT met'} |" for what, ok, value in lines]


def fmt(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def plot_paths(path: Path, rows: list[tuple[str, list[tuple[str, np.ndarray]]]]) -> None:
    """Top-down pelvis paths (x, z), one panel per entry of ``rows``, one line per motion."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4 * len(rows), 4), dpi=100)
    FigureCanvasAgg(fig)
    for i, (title, lines) in enumerate(rows):
        ax = fig.add_subplot(1, len(rows), i + 1)
        colors = iter(matplotlib.colormaps["tab20"].colors)  # 20 lines before a colour repeats
        for label, joints in lines:
            xz = joints[:, 0, [0, 2]] - joints[0, 0, [0, 2]]
            real = label == "real dancer"
            ax.plot(xz[:, 0], xz[:, 1], lw=2 if real else 1, label=label,
                    color="black" if real else next(colors), zorder=3 if real else 2)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, help="Dance-with-Melody folder")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0, help="seed of the random real clips baseline")
    parser.add_argument("--split", default="test", choices=("test", "val"),
                        help="the songs danced (default test; val for choosing between training runs)")
    parser.add_argument("--old", default="OLD", help="row name of the old bundled model (FID target)")
    parser.add_argument("--no-long", action="store_true", help="skip the 10-minute song (travel)")
    parser.add_argument("--out", required=True, help="folder for targets.json, filmstrip.png and paths.png")
    parser.add_argument("models", nargs="+", metavar="NAME=MODEL[@GENRE]",
                        help="model files; the first is the one the targets are checked for; "
                             "@GENRE dances with --genre GENRE (@own: each song's own genre)")
    args = parser.parse_args()
    dataset = DwmDataset(args.dwm)
    tests = dataset.sequences(args.split)
    n = int(args.seconds * FPS)
    gt = {seq: dataset.gt_joints(seq)[:n] for seq in tests}
    models = [parse_row(m) for m in args.models]
    out = Path(args.out)
    rows = generate_rows(models, dataset, tests, args.seconds, out / "dances")
    roots = {} if args.no_long else long_roots(models, long_song(dataset, tests, out / "dances"), out / "dances")
    travel = {name: max_travel(r) for name, r in roots.items()}
    travel["Ground Truth"] = max(max_travel(dataset.gt_joints(seq)) for seq in tests)
    rows["Random real clips"] = {"seed0": random_real(dataset, tests, args.seconds, args.seed)}
    table = score(rows, gt, dataset, args.seconds, travel)
    out.mkdir(parents=True, exist_ok=True)
    (out / "targets.json").write_text(json.dumps({"tests": tests, "seconds": args.seconds,
                                                   "rows": table}, indent=2) + "\n")
    print(f"DWM {args.split} split ({len(tests)} songs x {args.seconds:g} s, seed bank, 60 fps; "
          f"travel over {LONG_MINUTES:g} min, Ground Truth: the largest over the whole captures)\n")
    print("| Method | rep 5 s | rep 10 s | seeds | shift | floor m/s | × GT | travel m | body m/s | × GT "
          "| last/first 10 s | FID_k | FID_g | MD_k | MD_g | BAS |")
    print("|---|" + "---:|" * 15)
    for name, r in table.items():
        print(f"| {name} | {fmt(r['rep5'])} | {fmt(r['rep10'])} | {fmt(r['seeds'])} | {fmt(r['shift'])} | "
              f"{fmt(r['floor'])} | {fmt(r['floor_ratio'])} | {fmt(r['travel'], 1)} | {fmt(r['speed'])} | "
              f"{fmt(r['speed_ratio'])} | {fmt(r['last_first'])} | {fmt(r['fid_k'], 0)} | {fmt(r['fid_g'], 0)} | "
              f"{fmt(r['div_k'])} | {fmt(r['div_g'])} | {fmt(r['bas'], 4)} |")
    new = models[0][0]
    print(f"\n| target ({new}) | measured | |\n|---|---:|---|")
    print("\n".join(checks(table, new, args.old if args.old in table else None)))
    from danceanyway.export.video import render_filmstrip

    times = [2.5 * i for i in range(12)] + [29.5]
    strip, paths = [], []
    for seq in tests[:2]:
        strip += [(f"{seq}\nreal dancer", gt[seq]), (f"{seq}\n{new} seed 0", rows[new]["seed0"][seq]),
                  (f"{seq}\n{new} seed 1", rows[new]["seed1"][seq])]
        paths.append((f"{seq}, 30 s", [("real dancer", gt[seq])] + [
            (f"{name} seed {s}", rows[name][f"seed{s}"][seq]) for name, _, _ in models for s in (0, 1)]))
    if roots:
        paths.append((f"{LONG_MINUTES:g}-minute song, seed 0", list(roots.items())))
    render_filmstrip(out / "filmstrip.png", strip, fps=FPS, times=times, overwrite=True)
    plot_paths(out / "paths.png", paths)
    print(f"\nwrote {out / 'targets.json'}, {out / 'filmstrip.png'} and {out / 'paths.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
