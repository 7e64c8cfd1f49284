"""One grouped Held-Karp: the cheapest path from a start through one point of each group.

``dp[S, c]`` is the cheapest path that leaves the start, visits one point of every
group in the set ``S`` (a bit mask) and ends at point ``c`` (whose group is in ``S``):
``dp[{g(c)}, c] = first_cost[c]`` and ``dp[S + {j}, b] = min_a dp[S, a] + pair_cost[a, b]``
for the points b of group j. With one point per group it is the classic open-path
Held-Karp of the exact scheduler (:mod:`skytwin.scheduling.exact`); with several
candidate service points per GU it is the planner's generalised travelling-salesman
path (:mod:`skytwin.planning.tour`). O(2^K C^2) work in numpy layers, O(2^K C) memory.
"""

from __future__ import annotations

import numpy as np


def grouped_held_karp(
    first_cost: np.ndarray, pair_cost: np.ndarray, group: np.ndarray
) -> list[int]:
    """The cheapest sequence of candidate points visiting every group once (exact).

    Args:
        first_cost: (C,) cost from the start to each point.
        pair_cost: (C, C) cost between points.
        group: (C,) int GU of each point, values 0..K-1, every GU present.

    Returns:
        Point indices in visiting order, one per GU.
    """
    group = np.asarray(group)
    k = int(group.max()) + 1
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
