"""Seconds per named stage of a job (``Dance.timings``, read by the benchmarks)."""

from __future__ import annotations

import contextlib
import time
from typing import Iterator


class StageClock:
    """Seconds per named stage, summed over repeats: ``with clock("rps"): ...``.

    ``Dance.timings`` for the benchmarks. A stage timed inside another is subtracted from the
    outer one, so the stages add up to the whole.
    """

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._inner: list[float] = []

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        self._inner.append(0.0)
        try:
            yield
        finally:
            spent = time.perf_counter() - start
            inner = self._inner.pop()
            self.timings[name] = self.timings.get(name, 0.0) + spent - inner
            if self._inner:
                self._inner[-1] += spent
