"""Suite-wide settings.

- ``tests/`` is put on ``sys.path``, so test modules import their shared helpers as
  ``from fixtures.<module> import ...`` (tests/fixtures/) under any ``--import-mode``.
- One intra-op thread per test process: the suite runs on 2-core CI machines, where torch's
  default of one thread per core oversubscribes and makes small-tensor tests several times slower.
"""

import sys
from pathlib import Path

import pytest

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


@pytest.fixture(autouse=True, scope="session")
def _single_thread_torch():
    try:
        import torch
    except ImportError:  # metrics/skeleton tests run without torch
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory):
    """A trained-looking tiny model file (fixtures.models.make_model_file), made once per run."""
    from fixtures.models import make_model_file

    return make_model_file(tmp_path_factory.mktemp("model") / "tiny.pt")
