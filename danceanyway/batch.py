"""Many inputs, one output folder: the batch driver behind ``generate`` and ``convert``.

Each input becomes ``OUTDIR/<name>.<ext>`` for every requested format. The steps:

1. plan: every input's outputs are free (no two inputs write one file; none exists unless
   ``overwrite``), before any work;
2. for each planned input: make the dance, then write all of its files together
   (:func:`danceanyway.motion.write_motions`: all or none);
3. a failed input (one of this package's errors, or an OS error such as a full disk or a
   read-only folder) is recorded with its reason and the other inputs still go on.

The commands print the result; nothing here prints.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from .errors import ConfigError, DanceAnyWayError, describe_error
from .io import check_writable
from .motion import write_motions


@dataclass
class BatchResult:
    """What became of every input, in input order.

    Attributes
    ----------
    done : list of (input, outputs, dance, seconds)
        The inputs written, with the time each took.
    failed : list of (input, reason)
        One line each, the input's own error message.
    """

    done: list[tuple[str, list[Path], Any, float]] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)


def output_paths(name: str, out_dir: Path, formats: Sequence[str]) -> list[Path]:
    """``OUTDIR/<name>.<ext>`` for every format."""
    return [out_dir / f"{name}.{ext}" for ext in formats]


def run_batch(inputs: Sequence[str | os.PathLike], *, out_dir: Path, formats: Sequence[str],
              overwrite: bool, name_of: Callable[[Path], str], check: Callable[[Path], None],
              make: Callable[[Path], Any],
              on_error: Callable[[str, str], None] | None = None,
              on_done: Callable[[str, list[Path], Any, float], None] | None = None,
              write_options: dict[str, Any] | None = None) -> BatchResult:
    """Plan, make and write every input (module docstring).

    Parameters
    ----------
    inputs : sequence of path
    out_dir : Path
    formats : sequence of str
        Output suffixes without the dot (``motion.writable_formats()``).
    overwrite : bool
    name_of : callable
        The output name of an input (a song's stem, a DWM folder's name).
    check : callable
        Raises one of this package's errors for an input that cannot be used (before any work).
    make : callable
        The input's dance (an :class:`~danceanyway.motion.Exportable`).
    on_error, on_done : callable, optional
        Called as each input fails or is written (for messages while the batch runs).
    write_options : dict, optional
        Writer options for :func:`~danceanyway.motion.write_motions` (``figure``).
    """
    result = BatchResult()
    plans = _plan(inputs, out_dir=out_dir, formats=formats, overwrite=overwrite, name_of=name_of,
                  check=check, result=result, on_error=on_error)
    for item, outputs in plans:
        start = time.perf_counter()
        try:
            dance = make(item)
            out_dir.mkdir(parents=True, exist_ok=True)
            write_motions(dance, outputs, overwrite=overwrite, **(write_options or {}))
        except (DanceAnyWayError, OSError) as exc:
            _fail(result, str(item), describe_error(exc), on_error)
            continue
        result.done.append((str(item), outputs, dance, time.perf_counter() - start))
        if on_done is not None:
            on_done(str(item), outputs, dance, time.perf_counter() - start)
    order = {str(Path(i)): k for k, i in enumerate(inputs)}
    result.failed.sort(key=lambda f: order.get(f[0], len(order)))
    return result


def _plan(inputs: Sequence[str | os.PathLike], *, out_dir: Path, formats: Sequence[str], overwrite: bool,
          name_of: Callable[[Path], str], check: Callable[[Path], None], result: BatchResult,
          on_error: Callable[[str, str], None] | None) -> list[tuple[Path, list[Path]]]:
    plans: list[tuple[Path, list[Path]]] = []
    claimed: dict[Path, Path] = {}
    for item in (Path(i) for i in inputs):
        outputs = output_paths(name_of(item), out_dir, formats)
        try:
            check(item)
            for target in outputs:
                if target in claimed:
                    raise ConfigError(f"{item}: its output {target} is also the output of {claimed[target]}")
                check_writable(target, overwrite=overwrite)
        except DanceAnyWayError as exc:
            _fail(result, str(item), str(exc), on_error)
            continue
        claimed.update({target: item for target in outputs})
        plans.append((item, outputs))
    return plans


def _fail(result: BatchResult, item: str, reason: str, on_error: Callable[[str, str], None] | None) -> None:
    result.failed.append((item, reason))
    if on_error is not None:
        on_error(item, reason)
