"""The datasets: one reader module each, behind one protocol, found through one registry, as the
motion formats are (``danceanyway.motion.formats``).

A dataset module defines a reader class (the :class:`Dataset` protocol) and
``DATASET = DatasetKind(...)``: its name, the command-line options that give its folders, and
how to open it. ``prepare`` (:func:`~danceanyway.data.cache.prepare_cache`), the evaluation
protocol and ``evaluate`` take their datasets from here, by name. Adding a dataset is its
module, its name in :data:`MODULES` and its test.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from ..errors import DatasetError
from ..registry import collect

#: The dataset modules of this package, in the order their sequences are merged in a cache.
MODULES = ("aist", "dwm", "motionmind")


class Dataset(Protocol):
    """What a dataset reader offers.

    ``own_music``: its sequences dance to their own songs, so the music says the genre (the
    "no genre" input is trained on them). ``ignore_list``: sequence names left out everywhere.
    """

    kind: str
    own_music: bool
    ignore_list: Sequence[str]

    def sequences(self, split: str) -> list[str]: ...
    def music_id(self, seq: str) -> str: ...
    def genre(self, seq: str) -> str | None: ...
    def music_path(self, seq: str) -> Path: ...
    def music_start(self, seq: str) -> float: ...
    def motion(self, seq: str, *, fps: int) -> tuple[np.ndarray, np.ndarray, int]: ...


class EvaluableDataset(Dataset, Protocol):
    """A dataset the Table 1 protocol scores against (``DatasetKind.evaluable``)."""

    def reference_sequences(self) -> list[str]: ...
    def gt_joints(self, seq: str) -> np.ndarray: ...
    def seed_source(self, seq: str) -> Path: ...


@dataclass(frozen=True)
class DatasetKind:
    """One dataset's entry in the registry.

    Attributes
    ----------
    name : str
        Its name: the option that gives its folder (``--<name>``) and ``Dataset.kind``.
    options : dict of str to str
        Every option it takes (its own name first) and its help text.
    open : callable
        ``open(values, opened, out_dir) -> Dataset``: ``values`` its options' values (its own
        folder not None), ``opened`` the datasets opened before it (by name), ``out_dir`` the
        cache folder when preparing one (None when evaluating).
    title : str
        How the protocol's record names it ("aist++").
    evaluable : bool
        Whether the Table 1 protocol scores against it (:class:`EvaluableDataset`).
    eval_splits : str
        The splits it is evaluated on by default (``"test+val"``).
    reference : str
        Its reference set, in words, for the protocol's record.
    """

    name: str
    options: Mapping[str, str]
    open: Callable[[Mapping[str, Any], Mapping[str, Dataset], Path | None], Dataset]
    title: str
    evaluable: bool = False
    eval_splits: str = "test"
    reference: str = ""


@lru_cache(maxsize=1)
def registry() -> dict[str, DatasetKind]:
    """Every dataset of this package, by name, in :data:`MODULES` order."""
    return collect((f"{__package__}.{name}" for name in MODULES), attribute="DATASET", entry=DatasetKind)


def dataset_options(*, evaluable: bool = False) -> dict[str, str]:
    """Every option of the datasets (``--aist``, ``--music``, ``--dwm``, ...) and its help."""
    return {opt: text for kind in registry().values() if kind.evaluable or not evaluable
            for opt, text in kind.options.items()}


def open_datasets(values: Mapping[str, Any], *, out_dir: Path | None = None,
                  evaluable: bool = False) -> list[Dataset]:
    """The datasets whose folder ``values`` gives (by option name), opened in registry order.

    Raises
    ------
    DatasetError
        If none is given, or one is given without the options it needs.
    """
    kinds = [k for k in registry().values() if k.evaluable or not evaluable]
    given = [k for k in kinds if values.get(k.name) is not None]
    if not given:
        flags = ", ".join(f"--{k.name}" for k in kinds)
        raise DatasetError(f"no dataset given: pass a dataset folder ({flags})")
    opened: dict[str, Dataset] = {}
    for kind in given:
        opened[kind.name] = kind.open(values, opened, out_dir)
    return list(opened.values())
