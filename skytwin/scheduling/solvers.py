"""One interface for every scheduler: positions, start, rng -> :class:`ScheduleResult`.

Methods (see :data:`SOLVERS`): ``greedy``, ``random``, ``classic-sa``, ``adaptive-sa``
(the paper's Algorithm 1), ``exact`` (Held-Karp, K <= 16), and each of them followed
by the iterated 2-opt / or-opt polish of :mod:`skytwin.scheduling.local_search` as
``<method>+ls`` (beyond the paper; its kicks come from the same ``rng``, after the
base solver's draws, so a ``+ls`` run starts from exactly the base run's result).
A ``+ls`` result's history is its base history with the polished cost appended as
one last entry, so ``history_m[-1] == cost_m`` holds for every method.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from types import MappingProxyType

import numpy as np

from skytwin.config import SchedulerConfig
from skytwin.scheduling.annealing import adaptive_sa, classic_sa
from skytwin.scheduling.baselines import greedy, random_search
from skytwin.scheduling.cost import (
    check_positions,
    padded_distances_m,
    padded_path_cost_m,
    path_cost_m,
    path_to_order,
)
from skytwin.scheduling.exact import exact
from skytwin.scheduling.local_search import iterated_polish

LS_SUFFIX = "+ls"


@dataclass(frozen=True)
class ScheduleResult:
    """A user schedule and how it was found.

    Attributes:
        order: (K,) int permutation of range(K); ``order[0]`` is served first.
        cost_m: total 3-D open-path length start -> users in order [m].
        history_m: (I,) best cost so far after each iteration [m] (length >= 1).
        method: the method name, e.g. ``"adaptive-sa+ls"``.
    """

    order: np.ndarray
    cost_m: float
    history_m: np.ndarray
    method: str


BaseSolver = Callable[[np.ndarray, np.random.Generator, SchedulerConfig], tuple[list, list]]
_BASE: dict[str, BaseSolver] = {
    "greedy": greedy,
    "random": random_search,
    "classic-sa": classic_sa,
    "adaptive-sa": adaptive_sa,
    "exact": exact,
}


def _run(
    base: str,
    with_ls: bool,
    users_m: np.ndarray,
    start_m: np.ndarray,
    rng: np.random.Generator,
    cfg: SchedulerConfig | None = None,
) -> ScheduleResult:
    """Solve one instance with a base solver, optionally polished."""
    users, start = check_positions(users_m, start_m)
    dist_m = padded_distances_m(users, start)
    path, history = _BASE[base](dist_m, rng, cfg or SchedulerConfig())
    if with_ls:
        path = iterated_polish(dist_m, path, rng)
        history = [*history, padded_path_cost_m(dist_m, path)]
    order = path_to_order(path)
    name = base + (LS_SUFFIX if with_ls else "")
    cost = path_cost_m(users, start, order)
    return ScheduleResult(order, cost, np.asarray(history, dtype=float), name)


def _registry() -> Mapping[str, Callable[..., ScheduleResult]]:
    """Every method name -> ``fn(users_m, start_m, rng, cfg=None) -> ScheduleResult``."""
    table: dict[str, Callable[..., ScheduleResult]] = {}
    for with_ls in (False, True):
        for base in _BASE:
            table[base + (LS_SUFFIX if with_ls else "")] = partial(_run, base, with_ls)
    return MappingProxyType(table)


SOLVERS = _registry()
"""Read-only mapping: method name -> ``fn(users_m, start_m, rng, cfg=None)``."""


def solve(
    method: str,
    users_m: np.ndarray,
    start_m: np.ndarray,
    rng: np.random.Generator,
    cfg: SchedulerConfig | None = None,
) -> ScheduleResult:
    """Order the GUs for one flight.

    Args:
        method: a key of :data:`SOLVERS`, e.g. ``"adaptive-sa"`` or ``"adaptive-sa+ls"``.
        users_m: (K, 3) GU positions [m] (z = 0 on the ground).
        start_m: (3,) UAV start position [m] (at altitude).
        rng: the only source of randomness; the same seed gives the same order.
        cfg: SA settings (T0, C_r, I_max, beta_o, alpha_o); the paper's by default.
            ``cfg.method`` is ignored: ``method`` decides.

    Returns:
        The schedule, its cost [m] and its per-iteration history [m].

    Raises:
        ValueError: for an unknown method (the message lists the allowed ones), bad
            positions, or ``exact`` with K > 16.
    """
    if method not in SOLVERS:
        raise ValueError(f"unknown scheduling method {method!r}; allowed: {', '.join(SOLVERS)}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return SOLVERS[method](users_m, start_m, rng, cfg)
