"""Where torch runs: one rule for every command and the library (``auto``, ``cpu``, ``cuda[:N]``).

``resolve_device`` is called once, where a device name enters (the CLI's ``--device``, the
``device=`` argument of :func:`danceanyway.generate` and :func:`~danceanyway.model_file.load_model`,
training's process setup); everything after it receives a ``torch.device``.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING, Any, Iterator

from .errors import ConfigError

if TYPE_CHECKING:
    import torch

#: What ``--device`` and ``device=`` accept (the CLI's help text).
DEVICE_CHOICES = "auto, cpu, cuda or cuda:N"


def resolve_device(device: Any = "auto", *, local_rank: int = 0) -> torch.device:
    """A device name (or a ``torch.device``) as the ``torch.device`` to run on.

    ``"auto"`` is CUDA when it is available, else the CPU. ``"cuda"`` is this process's GPU:
    ``cuda:<local_rank>`` (modulo the GPUs present), so under ``torchrun`` every rank takes its
    own and a single process takes GPU 0. ``"cuda:N"`` is GPU N exactly.

    Raises
    ------
    ConfigError
        For any other name, CUDA asked for where none is available, or an index beyond the GPUs
        present.
    """
    import torch  # here, not at the top: the commands' parsers name DEVICE_CHOICES without torch

    if isinstance(device, torch.device):
        name = str(device)
    elif isinstance(device, str):
        name = device.strip().lower()
    else:
        raise ConfigError(f"device={device!r}: expected {DEVICE_CHOICES}")
    if name == "cpu" or (name == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    if name not in ("auto", "cuda") and not (name.startswith("cuda:") and name[5:].isdigit()):
        raise ConfigError(f"device={device!r}: expected {DEVICE_CHOICES}")
    if not torch.cuda.is_available():
        raise ConfigError(f"device={device!r}: CUDA is not available on this machine (use cpu or auto)")
    count = torch.cuda.device_count()
    if ":" not in name:
        return torch.device("cuda", local_rank % max(count, 1))
    index = int(name[5:])
    if index >= count:
        raise ConfigError(f"device={device!r}: only {count} CUDA device(s) present")
    return torch.device("cuda", index)


@contextlib.contextmanager
def one_cpu_thread(device: Any) -> Iterator[None]:
    """Run torch on one CPU thread for the block (the previous count is restored).

    Batch-1 calls on 70-frame windows are too small for intra-op threads to pay off: on a busy
    2-core machine 2 threads made BPS 60x slower than 1 (oversubscription). On CUDA: no change.
    """
    import torch

    if torch.device(device).type != "cpu":
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
