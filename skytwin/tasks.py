"""Where a batch of missions runs: a local process pool or a Ray cluster (one task runner).

- ``local``: a process pool over the machine's cores (``workers``, default all; spawned
  processes, one torch thread each), or in this process when ``workers == 1`` (which
  then also runs with one torch thread: on a loaded 2-core machine two threads made a
  policy step 10x slower, measured);
- ``ray``: the same tasks as Ray tasks (one CPU each), on the cluster at ``address`` or
  on a local Ray instance started for the run and shut down after it. Ray is the
  optional extra ``pip install 'skytwin[ray]'``. On a remote cluster the workers need
  skytwin installed and this repository on their path (``PYTHONPATH`` is set to it).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from skytwin.threads import one_thread

BACKENDS = ("local", "ray")
TASK_RETRIES = 3
"""Times Ray runs a task again whose worker died (killed, out of memory, a lost node):
every task is a pure function of its arguments, so a rerun gives the same result."""


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
) -> list[Any]:
    """``[fn(t) for t in tasks]``, in parallel on ``backend``; results in task order.

    Args:
        fn: a module-level (picklable) function.
        tasks: its arguments, one per task (picklable).
        backend: ``local`` (process pool) or ``ray``.
        workers: processes or local Ray CPUs (None: the machine's cores).
        address: Ray cluster address; None starts a local Ray instance.

    Raises:
        ValueError: unknown backend. RuntimeError: ``ray`` asked for but not installed.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend = {backend!r}; allowed: {', '.join(BACKENDS)}")
    if not tasks:
        return []
    if backend == "ray":
        return _run_ray(fn, tasks, workers, address)
    return _run_local(fn, tasks, workers)


def _run_local(fn: Callable, tasks: Sequence[Any], workers: int | None) -> list[Any]:
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    workers = min(workers or os.cpu_count() or 1, len(tasks))
    if workers <= 1:
        one_thread()  # in this process too: two torch threads on a busy 2-core box crawl
        return [fn(t) for t in tasks]
    ctx = get_context("spawn")  # fork after torch has started threads can deadlock
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=one_thread) as pool:
        return list(pool.map(fn, tasks, chunksize=1))


def _run_ray(fn: Callable, tasks: Sequence[Any], workers: int | None, address: str | None):
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError(
            "backend 'ray' needs the optional extra: pip install 'skytwin[ray]'"
        ) from exc
    started = not ray.is_initialized()
    if started:
        ray.init(**_ray_init_args(workers, address))
    try:
        remote = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(_ray_task)
        return ray.get([remote.remote(fn, t) for t in tasks])
    finally:
        if started:
            ray.shutdown()


def _ray_init_args(workers: int | None, address: str | None) -> dict[str, Any]:
    """Local instance: ``workers`` CPUs; the repository on the workers' path either way."""
    from skytwin.paths import source_root

    root = source_root()  # a checkout: the workers import skytwin from it
    path = os.pathsep.join(p for p in (root and str(root), os.environ.get("PYTHONPATH")) if p)
    args: dict[str, Any] = {
        "runtime_env": {"env_vars": {"PYTHONPATH": path, "OMP_NUM_THREADS": "1"}},
        "log_to_driver": False,
    }
    if address:
        return {"address": address, **args}
    return {"num_cpus": workers or os.cpu_count() or 1, "include_dashboard": False, **args}


def _ray_task(fn: Callable, task: Any) -> Any:
    one_thread()
    return fn(task)
