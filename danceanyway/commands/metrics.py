"""`danceanyway metrics`: FID_k, FID_g, diversity, BAS and PFC for folders of motions."""

from __future__ import annotations

import argparse
import json
import math
import sys

from ..skeleton import SMPL_FPS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--gt", required=True, metavar="DIR",
                        help="folder of ground-truth motions (.npz joints, AIST++ .pkl, EDGE .pkl)")
    parser.add_argument("--pred", required=True, metavar="DIR", help="folder of generated motions")
    parser.add_argument("--music", metavar="DIR", default=None,
                        help="folder of music (NAME.wav, or the AIST++ music id mBR0.wav); enables BAS")
    parser.add_argument("--fps", type=float, default=float(SMPL_FPS),
                        help="frame rate of files that do not state their own (default 60); "
                             "every motion is measured at 60 fps")
    parser.add_argument("--max-seconds", type=float, default=20.0,
                        help="FID/diversity window from the start of each motion (default 20; 0 = whole motion)")
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")


def _finite_or_none(value: float | None) -> float | None:
    # JSON has no NaN or Infinity: a metric that cannot be computed is null
    return None if value is None or not math.isfinite(value) else value


def run(args: argparse.Namespace) -> int:
    from ..metrics.evaluate import evaluate_folders, markdown_table

    max_seconds = None if args.max_seconds == 0 else args.max_seconds
    result = evaluate_folders(
        args.gt, args.pred, music_dir=args.music, fps=args.fps, max_seconds=max_seconds,
        progress=sys.stderr.isatty(),
    )
    if args.json:
        clean = {row: {k: _finite_or_none(v) for k, v in values.items()} for row, values in result.items()}
        print(json.dumps({"pred": clean["pred"], "gt": clean["gt"]}, indent=2))
    else:
        print(markdown_table([("Prediction", result["pred"])], gt=result["gt"]))
    return 0
