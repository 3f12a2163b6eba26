"""``Dancer.dance`` and ``Dancer.stream`` warm, in one process (issue 35's targets).

For a synthesised song (120 BPM, default 3 minutes) and the bundled model, after a warm-up
song: the whole dance (``Dancer.dance``), the seconds until the stream's first piece, and the
whole stream, each the median of ``--repeats`` runs. The table gives seconds and the
real-time factor (seconds of song per second of work). Take it on an idle machine.

Usage: ``python benchmarks/bench_dancer.py [--seconds 180] [--repeats 3]``
"""

from __future__ import annotations

import statistics
import time
import warnings
from pathlib import Path

from _machine import machine_line  # benchmarks/_machine.py
from bench_generate import song_and_warmup, song_arguments  # the same synthesised song


def stream_times(dancer, song: Path) -> tuple[float, float, int]:
    """Seconds to the first piece, seconds to the last, and the number of pieces."""
    start = time.perf_counter()
    first, count = None, 0
    for _ in dancer.stream(song, seed=0):
        count += 1
        first = time.perf_counter() - start if first is None else first
    return first, time.perf_counter() - start, count


def main() -> None:
    args = song_arguments(__doc__.splitlines()[0], repeats=3)
    warnings.simplefilter("ignore")
    from danceanyway import Dancer

    song, warmup = song_and_warmup("bench_dancer_", args.seconds)
    dancer = Dancer(device="cpu")
    dancer.dance(warmup)
    list(dancer.stream(warmup))
    whole, first, streamed, pieces = [], [], [], 0
    for _ in range(args.repeats):
        start = time.perf_counter()
        dancer.dance(song, seed=0)
        whole.append(time.perf_counter() - start)
        f, s, pieces = stream_times(dancer, song)
        first.append(f)
        streamed.append(s)
    print(f"machine: {machine_line()}; {args.seconds:g} s song, median of {args.repeats}\n")
    print("| call | seconds | × real time |\n|---|---:|---:|")
    for name, values in (("Dancer.dance", whole), ("Dancer.stream: first piece", first),
                         (f"Dancer.stream: all {pieces} pieces", streamed)):
        m = statistics.median(values)
        print(f"| {name} | {m:.2f} | {args.seconds / m:.1f} |")


if __name__ == "__main__":
    main()
