"""The true optimum of the open-path schedule by Held-Karp dynamic programming.

``cost[S, k]`` is the shortest path that leaves the start, visits exactly the user set
``S`` (a bit mask) and ends at user ``k`` in ``S``:
``cost[{k}, k] = d(start, k)`` and ``cost[S, k] = min_j cost[S - {k}, j] + d(j, k)``.
The optimum is ``min_k cost[all, k]`` (the path is open: it ends at its last GU).  The
dynamic programme is :func:`skytwin.scheduling.held_karp.grouped_held_karp` with one
point per GU: O(K^2 2^K) work in numpy layers and O(K 2^K) memory.
"""

from __future__ import annotations

import numpy as np

from skytwin.config import SchedulerConfig
from skytwin.scheduling.held_karp import grouped_held_karp

MAX_EXACT_USERS = 16


def held_karp_order(dist_m: np.ndarray) -> list[int]:
    """Optimal user order (0-based) for a padded distance matrix (K + 2, K + 2) [m].

    Raises:
        ValueError: for K > 16 (2^K K^2 work would take minutes and gigabytes).
    """
    k = len(dist_m) - 2
    if k > MAX_EXACT_USERS:
        raise ValueError(
            f"exact (Held-Karp) supports at most {MAX_EXACT_USERS} users, got K = {k}; "
            "use adaptive-sa+ls for larger K"
        )
    if k == 0:
        return []
    du = dist_m[1 : k + 1, 1 : k + 1]
    return grouped_held_karp(dist_m[0, 1 : k + 1], du, np.arange(k))


def exact(
    dist_m: np.ndarray, rng: np.random.Generator, cfg: SchedulerConfig
) -> tuple[list[int], list[float]]:
    """Solver interface for Held-Karp; ``rng`` and ``cfg`` are unused. History has one entry."""
    k = len(dist_m) - 2
    path = [0, *(np.asarray(held_karp_order(dist_m), dtype=int) + 1).tolist(), k + 1]
    nodes = np.asarray(path)
    return path, [float(dist_m[nodes[:-1], nodes[1:]].sum())]
