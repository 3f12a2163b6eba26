"""What the grounding (issue 32) costs inside ``generate``, for a 3-minute song.

The bundled model dances a synthesised song (``bench_generate.make_song``, 120 BPM) at 30 fps,
warm (a 10 s song first). Then, on that dance's own model-rate motion, each step that issue
32 added is timed on its own (best of ``--repeats``):

- ``windows.limit_pose_speed`` (the whip limit) and ``floor.dancer_motion`` with the take's
  turns against it without them (the turning floor);
- ``upsample.output_motion`` with the grounding step against ``ground=False`` (the path every
  dance took before: upsample, rigidify, lift);

and set against the ``generate()`` call's own time. The share is the issue's bound (≤ 10 %).
A side-by-side run against another checkout is ``bench_against.py``; its run-to-run spread
(±15 % on this machine) is larger than the bound, which is why the steps are timed here too.

Usage: ``python benchmarks/bench_ground.py [--seconds 180] [--repeats 5]``
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from _machine import best_of, machine_line  # benchmarks/_machine.py
from bench_generate import song_and_warmup, song_arguments  # the same synthesised song


def main() -> None:
    args = song_arguments(__doc__.splitlines()[0], repeats=5)
    warnings.simplefilter("ignore")

    from danceanyway import dancer, floor, pipeline, upsample, windows
    from danceanyway.model_file import load_model

    song, warmup = song_and_warmup("bench_ground_", args.seconds)
    loaded = load_model(None, device="cpu")
    dancer.generate(warmup, model=loaded, fps=30, seed=0)
    captured = {}
    original = pipeline.dancer_motion

    def capture(bones, root, **kw):
        captured.update(bones=bones, root=root, **kw)
        return original(bones, root, **kw)

    pipeline.dancer_motion = capture
    start = time.perf_counter()
    dance = dancer.generate(song, model=loaded, fps=30, seed=0)
    total = time.perf_counter() - start
    pipeline.dancer_motion = original
    fps, factor = int(dance.model_fps), 30 // int(dance.model_fps)
    bones, root = np.asarray(dance.bones, np.float64), np.asarray(dance.root, np.float64)
    raw = captured["bones"]
    rows = {
        "limit_pose_speed": best_of(lambda: windows.limit_pose_speed(raw, fps=fps), args.repeats),
        "dancer_motion, without turns": best_of(
            lambda: floor.dancer_motion(raw, captured["root"], travel="feet", fps=fps), args.repeats),
        "dancer_motion, with the take's turns": best_of(
            lambda: floor.dancer_motion(raw, captured["root"], travel="feet", fps=fps, turns=captured["turns"]),
            args.repeats),
        "output_motion, ground=False": best_of(
            lambda: upsample.output_motion(bones, root, factor=factor, model_fps=fps, ground=False), args.repeats),
        "output_motion, grounded": best_of(
            lambda: upsample.output_motion(bones, root, factor=factor, model_fps=fps), args.repeats),
    }
    added = (rows["limit_pose_speed"]
             + rows["dancer_motion, with the take's turns"] - rows["dancer_motion, without turns"]
             + rows["output_motion, grounded"] - rows["output_motion, ground=False"])
    print(f"machine: {machine_line()}; {args.seconds:g} s song at 30 fps ({len(bones)} model frames), "
          f"best of {args.repeats}\n")
    print("| step | seconds |\n|---|---:|")
    for name, seconds in rows.items():
        print(f"| {name} | {seconds:.3f} |")
    print(f"| **issue 32's steps together** (whip limit, turns, grounding) | **{added:.3f}** |")
    print(f"| `generate()` call, warm, all of it | {total:.3f} |")
    print(f"\nshare of generate(): {added / total:.1%}")


if __name__ == "__main__":
    main()
