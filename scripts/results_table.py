"""Merge `danceanyway evaluate` reports into one Table-1 markdown table (GT row + one row each).

    python scripts/results_table.py reports/full=DanceAnyWay "reports/no-bps=− BPS" ...

Each argument is a report folder (or its report.json), optionally ``=LABEL``. The ground-truth
row comes from the first report; every report must have been measured under the same protocol
(split, seconds, reference set), otherwise the rows are not comparable and the script refuses.
"""

from __future__ import annotations

import argparse
import sys

from danceanyway.errors import DanceAnyWayError, DatasetError
from danceanyway.metrics import markdown_table
from danceanyway.protocol import read_report

# protocol fields that must agree for rows to share one table
SAME = ("split", "seconds", "fps", "n_sequences", "n_reference", "reference", "seed")


def build_table(specs: list[str], *, budget: str | None = None) -> str:
    """Markdown for ``specs`` (``"DIR"`` or ``"DIR=LABEL"``); see the module docstring."""
    rows, reports = [], []
    for spec in specs:
        path, _, label = spec.partition("=")
        report = read_report(path)
        reports.append((path, report))
        rows.append((label or report["protocol"].get("label") or path, report["pred"]))
    first_path, first = reports[0]
    for path, report in reports[1:]:
        for key in SAME:
            a, b = first["protocol"].get(key), report["protocol"].get(key)
            if a != b:
                raise DatasetError(
                    f"{path}: protocol {key}={b!r} differs from {first_path} ({a!r}); "
                    f"rows measured under different protocols cannot share a table"
                )
    proto = first["protocol"]
    lines = [
        markdown_table(rows, gt=first["gt"]), "",
        f"Split {proto['split']} ({proto['n_sequences']} sequences, first {proto['seconds']:g} s of "
        f"each song at {proto['fps']} fps), reference set of {proto['n_reference']} ground-truth "
        f"motions; ↓ lower, ↑ higher, → closer to Ground Truth is better.",
    ]
    if budget:
        lines.append(f"Same budget for every row: {budget}.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("reports", nargs="+", metavar="DIR[=LABEL]")
    parser.add_argument("--budget", default=None, help="training budget line printed under the table")
    args = parser.parse_args(argv)
    try:
        sys.stdout.write(build_table(args.reports, budget=args.budget))
    except DanceAnyWayError as exc:
        print(f"results_table: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
