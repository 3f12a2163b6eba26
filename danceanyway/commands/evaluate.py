"""`danceanyway evaluate`: the paper's Table 1 protocol, generate for a split and score it.

Example::

    danceanyway evaluate --aist aist_plusplus_final --music aist_music \\
        --checkpoint runs/paper/model.pt --out reports/paper

writes ``reports/paper/{report.json, report.md, beat_alignment.png, reference.txt}`` and the
generated dances ``reports/paper/pred/<seq>.npz``, which ``danceanyway metrics --gt ...
--pred reports/paper/pred --music aist_music`` re-scores.
"""

from __future__ import annotations

import argparse
import sys

from .shared import add_dataset_arguments, add_device_argument, dataset_values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_dataset_arguments(parser, evaluable=True)  # one of them: --aist with --music, or --dwm
    parser.add_argument("--checkpoint", required=True, metavar="CKPT", help="model file (RUN/model.pt)")
    parser.add_argument("--out", required=True, metavar="REPORT_DIR", help="report folder")
    parser.add_argument("--split", default=None,
                        help="splits to generate for, joined by '+' (default: test+val on AIST++, "
                             "40 sequences; test on Dance with Melody, 6 sequences)")
    parser.add_argument("--seconds", type=float, default=20.0,
                        help="seconds generated per song, also the FID/diversity window (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="base seed of the generation noise (default 0)")
    add_device_argument(parser, help="where the networks run")
    parser.add_argument("--label", default=None, help="row name in report.md (default: DanceAnyWay)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing report and regenerate every dance")
    parser.add_argument("--quiet", action="store_true", help="no progress bars and no table on stdout")


def run(args: argparse.Namespace) -> int:
    from ..metrics import markdown_table
    from ..protocol import REPORT_JSON, evaluate_checkpoint

    report = evaluate_checkpoint(
        sources=dataset_values(args), checkpoint=args.checkpoint, out_dir=args.out,
        splits=args.split, seconds=args.seconds, seed=args.seed, device=args.device,
        overwrite=args.overwrite, progress=not args.quiet, label=args.label,
    )
    if not args.quiet:
        print(markdown_table([(report["protocol"]["label"], report["pred"])], gt=report["gt"]))
        print(f"report: {args.out}/{REPORT_JSON}", file=sys.stderr)
    return 0
