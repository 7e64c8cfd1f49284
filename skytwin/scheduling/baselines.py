"""Baseline schedulers: nearest-neighbour greedy and best-of-i random orders."""

from __future__ import annotations

import numpy as np

from skytwin.config import SchedulerConfig


def greedy_path(dist_m: np.ndarray) -> list[int]:
    """Nearest-neighbour padded path: from the start, always fly to the closest unserved GU.

    Ties go to the lower GU index, so the result is deterministic.

    Args:
        dist_m: (K + 2, K + 2) padded distance matrix [m].

    Returns:
        The padded node path ``[0, ..., K + 1]`` as a list.
    """
    k = len(dist_m) - 2
    users = dist_m[1 : k + 1, 1 : k + 1]
    left = np.ones(k, dtype=bool)
    order, here = [], dist_m[0, 1 : k + 1]
    for _ in range(k):
        nxt = int(np.argmin(np.where(left, here, np.inf)))
        order.append(nxt)
        left[nxt] = False
        here = users[nxt]
    return [0, *(np.asarray(order, dtype=int) + 1).tolist(), k + 1]


def greedy(
    dist_m: np.ndarray, rng: np.random.Generator, cfg: SchedulerConfig
) -> tuple[list[int], list[float]]:
    """Greedy solver interface; ``rng`` and ``cfg`` are unused. History has one entry."""
    path = greedy_path(dist_m)
    nodes = np.asarray(path)
    return path, [float(dist_m[nodes[:-1], nodes[1:]].sum())]


def random_search(
    dist_m: np.ndarray, rng: np.random.Generator, cfg: SchedulerConfig
) -> tuple[list[int], list[float]]:
    """Best of i uniformly random orders after iteration i, for I_max iterations (>= 1).

    Args:
        dist_m: (K + 2, K + 2) padded distance matrix [m].
        rng: source of the random orders.
        cfg: ``cfg.iterations`` is the number of orders drawn (at least one).

    Returns:
        ``(best_path, history_m)`` with history of length max(I_max, 1).
    """
    k, n = len(dist_m) - 2, max(cfg.iterations, 1)
    orders = rng.permuted(np.tile(np.arange(1, k + 1), (n, 1)), axis=1)
    paths = np.hstack([np.zeros((n, 1), int), orders, np.full((n, 1), k + 1)])
    costs = dist_m[paths[:, :-1], paths[:, 1:]].sum(axis=1)
    best = int(np.argmin(costs))
    return paths[best].tolist(), np.minimum.accumulate(costs).tolist()
