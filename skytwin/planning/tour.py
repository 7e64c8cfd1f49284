"""Visiting order and service points: exact Held-Karp over (visited GUs, service point).

Every GU k has a set of candidate service points; the tour starts at the UAV start and
picks one point per GU. Costs are additive: ``first_cost[c]`` from the start to point c,
``pair_cost[a, b]`` from point a to point b, both already in the planner's unit (slots,
with a small length tie-break). This is the generalised travelling-salesman path, solved
exactly by dynamic programming over (visited set, last point) for K <= ``MAX_EXACT``
(2^K K C states), else by nearest-neighbour on the cheapest points; in both cases the
points along the chosen order are then re-optimised exactly by :func:`best_chain`.
"""

from __future__ import annotations

import numpy as np

MAX_EXACT = 12
"""Largest K solved by Held-Karp."""


def held_karp_order(first_cost: np.ndarray, pair_cost: np.ndarray, group: np.ndarray) -> list[int]:
    """The cheapest sequence of candidate points visiting every group once.

    Args:
        first_cost: (C,) cost from the start to each point.
        pair_cost: (C, C) cost between points.
        group: (C,) int GU of each point, values 0..K-1, every GU present.

    Returns:
        Point indices in visiting order, one per GU.
    """
    group = np.asarray(group)
    k = int(group.max()) + 1
    if k > MAX_EXACT:
        return _greedy_order(first_cost, pair_cost, group, k)
    n = len(group)
    dp = np.full((1 << k, n), np.inf)
    parent = np.full((1 << k, n), -1, dtype=np.int64)
    for c in range(n):
        dp[1 << group[c], c] = first_cost[c]
    masks = np.arange(1 << k)
    pop = np.array([bin(s).count("1") for s in masks])
    cols = [np.flatnonzero(group == j) for j in range(k)]
    for size in range(1, k):
        layer = masks[pop == size]
        for j in range(k):
            src = layer[(layer >> j) & 1 == 0]
            if len(src):
                _relax(dp, parent, src, pair_cost[:, cols[j]], cols[j], j)
    return _unwind(dp, parent, group)


def _relax(dp, parent, src, to_j, cols_j, j) -> None:
    """dp[S + j, b] = min_a dp[S, a] + cost[a, b] for the points b of group j."""
    total = dp[src][:, :, None] + to_j[None, :, :]  # (S, C, Cj)
    best = total.argmin(axis=1)
    value = np.take_along_axis(total, best[:, None, :], axis=1)[:, 0, :]
    dst = src | (1 << j)
    old = dp[dst][:, cols_j]
    better = value < old
    dp[np.ix_(dst, cols_j)] = np.where(better, value, old)
    parent[np.ix_(dst, cols_j)] = np.where(better, best, parent[np.ix_(dst, cols_j)])


def _unwind(dp, parent, group) -> list[int]:
    """Read the optimal sequence back from the parent table."""
    full = dp.shape[0] - 1
    c = int(np.argmin(dp[full]))
    seq, mask = [], full
    while c >= 0:
        seq.append(c)
        prev = int(parent[mask, c])
        mask &= ~(1 << int(group[c]))
        c = prev
    return seq[::-1]


def _greedy_order(first_cost, pair_cost, group, k) -> list[int]:
    """Nearest neighbour on points: the cheapest next point of an unvisited GU."""
    seen = np.zeros(k, dtype=bool)
    cost = np.asarray(first_cost, dtype=float).copy()
    seq = []
    for _ in range(k):
        cost[seen[group]] = np.inf
        c = int(np.argmin(cost))
        seq.append(c)
        seen[group[c]] = True
        cost = pair_cost[c].astype(float).copy()
    return seq


def best_chain(first_cost: np.ndarray, pair_costs: list[np.ndarray]) -> tuple[list[int], float]:
    """Exact choice of one point per stage along a fixed order (Viterbi).

    Args:
        first_cost: (C_0,) cost from the start to the points of the first stage.
        pair_costs: K - 1 matrices (C_i, C_{i+1}) between consecutive stages.

    Returns:
        ``(indices, total)``: the chosen point of each stage and the total cost.
    """
    value = np.asarray(first_cost, dtype=float)
    back = []
    for cost in pair_costs:
        total = value[:, None] + cost
        back.append(total.argmin(axis=0))
        value = total.min(axis=0)
    idx = [int(np.argmin(value))]
    for b in reversed(back):
        idx.append(int(b[idx[-1]]))
    return idx[::-1], float(value.min())
