"""The package's one pickle reader: numpy arrays and plain containers, never code.

Motion pickles come from downloads and from other people's models (AIST++, EDGE, Bailando). A
plain ``pickle.load`` runs whatever a file's ``__reduce__`` names; this unpickler refuses every
global but the few numpy needs to rebuild arrays, so a tampered file fails with one line
instead of running anything.
"""

from __future__ import annotations

import math
import pickle
import warnings
from pathlib import Path
from typing import Any

from ..errors import MotionFormatError
from .core import check_regular_file

#: The largest pickle read (AIST++'s largest motion is about 2 MB).
MAX_PICKLE_BYTES = 2 << 30

_ALLOWED = {
    ("numpy", "ndarray"), ("numpy", "dtype"), ("_codecs", "encode"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
}


class _NumpyUnpickler(pickle._Unpickler):  # the Python unpickler: its REDUCE can be checked
    """Unpickler that only builds numpy arrays, numpy scalars and the builtin containers, each
    array no larger than the file could fill (``limit`` bytes): a 107-byte pickle declaring a
    2M x 72 array is refused before it is allocated."""

    def __init__(self, fh: Any, *, size: int, **kwargs: Any) -> None:
        super().__init__(fh, **kwargs)
        # 2x the file and 1 MiB of slack: numpy's own pickles hold each array's bytes once
        self.size, self.limit = size, 2 * size + (1 << 20)

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _ALLOWED or module == "numpy.dtypes":
            with warnings.catch_warnings():
                # numpy 2 reads numpy 1 pickles through the deprecated numpy.core alias.
                warnings.simplefilter("ignore", DeprecationWarning)
                return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")

    def load_reduce(self) -> None:
        func, args = self.stack[-2], self.stack[-1]
        name = getattr(func, "__name__", "")
        if name in ("ndarray", "_reconstruct") and isinstance(args, tuple):
            shape = args[0 if name == "ndarray" else 1] if len(args) > (0 if name == "ndarray" else 1) else ()
            dims = [int(d) for d in (shape if isinstance(shape, (tuple, list)) else (shape,))]
            if any(d < 0 for d in dims) or math.prod(dims) * 16 > self.limit:  # 16: the widest dtype
                raise pickle.UnpicklingError(f"an array of shape {tuple(dims)} cannot come from a "
                                             f"file of {self.size} bytes")
        super().load_reduce()

    dispatch = dict(pickle._Unpickler.dispatch)
    dispatch[pickle.REDUCE[0]] = load_reduce


def read_pickle(path: str | Path, *, what: str = "motion pickle") -> Any:
    """Unpickle ``path`` allowing numpy data only.

    Raises
    ------
    MotionFormatError
        Naming the file: missing, a folder, truncated, corrupt, or naming any global other than
        numpy's array builders (no code from the file runs).
    """
    path = Path(path)
    try:
        size = check_regular_file(path, limit=MAX_PICKLE_BYTES, what=what)
        with open(path, "rb") as fh:
            return _NumpyUnpickler(fh, size=size, encoding="latin1").load()
    except FileNotFoundError:
        raise MotionFormatError(f"{path}: motion file not found") from None
    except IsADirectoryError:
        raise MotionFormatError(f"{path}: is a directory, expected a {what} file") from None
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError,
            ImportError, IndexError, KeyError, MemoryError, RecursionError) as exc:
        raise MotionFormatError(f"{path}: not a readable {what} (truncated or corrupt: {exc})") from None
