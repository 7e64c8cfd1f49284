"""How many threads torch (and OpenMP) use: the one place they are set.

Batch-1 inference of small networks is fastest on one thread, and parallel workers
already use every core, so missions, evaluations and the workers of a sweep run on one
thread; a training uses what its run asks for, capped at the cores this process may
use.
"""

from __future__ import annotations

import os
import sys


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def set_torch_threads(threads: int | None = None) -> int:
    """Set torch's intra-op threads to ``threads`` (None: every core) capped at the cores."""
    import torch

    n = min(threads or available_cores(), available_cores())
    torch.set_num_threads(n)
    return n


def one_thread() -> None:
    """One torch/OpenMP thread, for a worker or a batch-1 flight.

    Sets the variables torch reads at import (cheap: torch is not imported here), and
    the thread count directly if torch is already loaded.
    """
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
