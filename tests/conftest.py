"""Suite-wide settings.

One intra-op thread per test process: the suite runs on 2-core CI machines, where torch's
default of one thread per core oversubscribes and makes small-tensor tests several times slower.
"""

import pytest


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
