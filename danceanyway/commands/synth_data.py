"""``danceanyway synth-data OUT``: write a procedural music + dance dataset in the AIST++ layout."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", metavar="OUT", help="dataset folder to create (AIST++ layout)")
    parser.add_argument("--sequences", type=int, default=20, help="number of dance sequences (>= 3, default 20)")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each sequence in seconds (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="random seed; the same seed writes identical files")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace another synthetic dataset in OUT, or write into a non-empty folder that is "
                             "not one (files that are not ours are never deleted)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..data.synth import write_synthetic_dataset

    summary = write_synthetic_dataset(args.out, sequences=args.sequences, seconds=args.seconds,
                                      seed=args.seed, overwrite=args.overwrite, progress=not args.quiet)
    print(summary.line())
    return 0
