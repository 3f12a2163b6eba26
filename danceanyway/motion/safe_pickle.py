"""The package's one pickle reader: numpy arrays and plain containers, never code.

Motion pickles come from downloads and from other people's models (AIST++, EDGE, Bailando). A
plain ``pickle.load`` runs whatever a file's ``__reduce__`` names; this unpickler refuses every
global but the few numpy needs to rebuild arrays, so a tampered file fails with one line
instead of running anything.
"""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path
from typing import Any

from ..errors import MotionFormatError

_ALLOWED = {
    ("numpy", "ndarray"), ("numpy", "dtype"), ("_codecs", "encode"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
}


class _NumpyUnpickler(pickle.Unpickler):
    """Unpickler that only builds numpy arrays, numpy scalars and the builtin containers."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _ALLOWED or module == "numpy.dtypes":
            with warnings.catch_warnings():
                # numpy 2 reads numpy 1 pickles through the deprecated numpy.core alias.
                warnings.simplefilter("ignore", DeprecationWarning)
                return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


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
        with open(path, "rb") as fh:
            return _NumpyUnpickler(fh, encoding="latin1").load()
    except FileNotFoundError:
        raise MotionFormatError(f"{path}: motion file not found") from None
    except IsADirectoryError:
        raise MotionFormatError(f"{path}: is a directory, expected a {what} file") from None
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError,
            ImportError, IndexError, KeyError, MemoryError, RecursionError) as exc:
        raise MotionFormatError(f"{path}: not a readable {what} (truncated or corrupt: {exc})") from None
