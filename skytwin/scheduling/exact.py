"""The true optimum of the open-path schedule by Held-Karp dynamic programming.

``cost[S, k]`` is the shortest path that leaves the start, visits exactly the user set
``S`` (a bit mask) and ends at user ``k`` in ``S``:
``cost[{k}, k] = d(start, k)`` and ``cost[S, k] = min_j cost[S - {k}, j] + d(j, k)``.
The optimum is ``min_k cost[all, k]`` (the path is open: it ends at its last GU). The
masks are processed one popcount layer at a time, each layer in one numpy expression,
so the work is O(K^2 2^K) in vectorised form (K = 12 takes milliseconds, K = 16
under a second) and the memory O(K 2^K).
"""

from __future__ import annotations

import numpy as np

from skytwin.config import SchedulerConfig

MAX_EXACT_USERS = 16


def _popcounts(n_bits: int) -> np.ndarray:
    """(2**n_bits,) number of set bits of every mask."""
    masks = np.arange(1 << n_bits)
    counts = np.zeros_like(masks)
    for bit in range(n_bits):
        counts += (masks >> bit) & 1
    return counts


def _fill_layer(cost: np.ndarray, parent: np.ndarray, masks: np.ndarray, du: np.ndarray) -> None:
    """Fill cost/parent rows of ``masks`` (one popcount layer) from the layer below.

    For k not in a mask, ``mask ^ (1 << k)`` is a larger, still-infinite mask, so
    ``cost[mask, k]`` correctly stays infinite.
    """
    k = du.shape[0]
    prev = masks[:, None] ^ (1 << np.arange(k))[None, :]  # (n, k): mask without k
    cand = cost[prev] + du.T[None, :, :]  # (n, k, j): end at k, coming from j
    best_j = cand.argmin(axis=2)
    cost[masks] = np.take_along_axis(cand, best_j[..., None], axis=2)[..., 0]
    parent[masks] = best_j


def _backtrack(cost: np.ndarray, parent: np.ndarray) -> list[int]:
    """User order (0-based) of the optimal path, from the full mask backwards."""
    mask = cost.shape[0] - 1
    last = int(np.argmin(cost[mask]))
    order = []
    while mask:
        order.append(last)
        mask, last = mask ^ (1 << last), int(parent[mask, last])
    return order[::-1]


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
    cost = np.full((1 << k, k), np.inf)
    parent = np.zeros((1 << k, k), dtype=np.int8)
    cost[1 << np.arange(k), np.arange(k)] = dist_m[0, 1 : k + 1]
    counts = _popcounts(k)
    for size in range(2, k + 1):
        _fill_layer(cost, parent, np.flatnonzero(counts == size), du)
    return _backtrack(cost, parent)


def exact(
    dist_m: np.ndarray, rng: np.random.Generator, cfg: SchedulerConfig
) -> tuple[list[int], list[float]]:
    """Solver interface for Held-Karp; ``rng`` and ``cfg`` are unused. History has one entry."""
    k = len(dist_m) - 2
    path = [0, *(np.asarray(held_karp_order(dist_m), dtype=int) + 1).tolist(), k + 1]
    nodes = np.asarray(path)
    return path, [float(dist_m[nodes[:-1], nodes[1:]].sum())]
