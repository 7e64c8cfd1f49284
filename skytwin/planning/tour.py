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

from skytwin.scheduling.held_karp import grouped_held_karp

MAX_EXACT = 12
"""Largest K solved by Held-Karp."""


def held_karp_order(first_cost: np.ndarray, pair_cost: np.ndarray, group: np.ndarray) -> list[int]:
    """The cheapest sequence of candidate points visiting every group once.

    Exact (:func:`skytwin.scheduling.held_karp.grouped_held_karp`) for K <=
    ``MAX_EXACT``, else nearest neighbour on the points.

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
    return grouped_held_karp(first_cost, pair_cost, group)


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
