"""The registries' one loop: a registry is a list of modules, each defining one entry under a
known name (``FORMAT`` for the motion formats, ``DATASET`` for the datasets)."""

from __future__ import annotations

import importlib
from typing import Iterable, TypeVar

T = TypeVar("T")


def collect(modules: Iterable[str], *, attribute: str, entry: type[T]) -> dict[str, T]:
    """Each module's ``attribute`` (an ``entry``), by the entry's ``name``, in the modules' order.

    Raises
    ------
    TypeError
        Naming a module that does not define one: a bug of the package, not a user's error.
    """
    entries: dict[str, T] = {}
    for name in modules:
        module = importlib.import_module(name)
        found = getattr(module, attribute, None)
        if not isinstance(found, entry):
            raise TypeError(f"{module.__name__}: a module of this registry must define "
                            f"{attribute} = {entry.__name__}(...)")
        entries[found.name] = found  # type: ignore[attr-defined]
    return entries
