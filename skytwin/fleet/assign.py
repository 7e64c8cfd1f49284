"""Scheduling across the fleet: which UAV serves which GUs, and in what order.

The fleet's mission ends when its last UAV finishes, so the GUs are split to make the
*longest* open tour short (min-max multiple TSP; a tour starts at its UAV's start, at
altitude, and ends at its last GU, as the single-UAV scheduler's paths do):

1. **Partition** (:func:`assign_min_max`): greedy insertion (farthest GU first, into the
   tour where it leaves the longest tour shortest) and ``RESTARTS`` random splits, each
   improved by local search on the longest tour (move one of its GUs to another tour,
   or swap one with another tour's, each at its cheapest insertion, 2-opt after every
   change) while the (longest, total) pair drops; the best result is kept.
2. **Order**: each UAV's GUs are then ordered by the single-UAV scheduler of the config
   (``scheduler.method``: the paper's adaptive SA), kept when it beats the local
   search's order.

:func:`exact_min_max` is the reference for small instances: the optimal open path of
every GU subset from every start (Held-Karp over subsets), then the best split by
dynamic programming over subsets (O(N 3^K)); K <= 12 in a few seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skytwin.config import Config


@dataclass(frozen=True)
class FleetSchedule:
    """Each UAV's GUs in service order, and the tour lengths [m]."""

    orders: tuple[tuple[int, ...], ...]
    lengths_m: tuple[float, ...]

    @property
    def longest_m(self) -> float:
        """The longest tour [m] (what min-max minimises)."""
        return max(self.lengths_m) if self.lengths_m else 0.0


def _dist(users_m: np.ndarray, starts_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, K) GU-GU and (N, K) start-GU distances [m] (3-D)."""
    uu = np.linalg.norm(users_m[:, None, :] - users_m[None, :, :], axis=2)
    su = np.linalg.norm(starts_m[:, None, :] - users_m[None, :, :], axis=2)
    return uu, su


def _length(order: list[int], start: np.ndarray, uu: np.ndarray) -> float:
    if not order:
        return 0.0
    return float(start[order[0]] + sum(uu[a, b] for a, b in zip(order, order[1:], strict=False)))


def _cheapest_insertion(order: list[int], g: int, start: np.ndarray, uu: np.ndarray):
    """(length after, position) of inserting GU g where it adds least."""
    best = (math.inf, 0)
    for pos in range(len(order) + 1):
        trial = order[:pos] + [g] + order[pos:]
        best = min(best, (_length(trial, start, uu), pos))
    return best


def _two_opt(order: list[int], start: np.ndarray, uu: np.ndarray) -> list[int]:
    """2-opt on an open path with a fixed start (reverse segments while it shortens)."""
    best, best_len = list(order), _length(order, start, uu)
    improved = True
    while improved:
        improved = False
        for i in range(len(best) - 1):
            for j in range(i + 1, len(best)):
                trial = best[:i] + best[i : j + 1][::-1] + best[j + 1 :]
                length = _length(trial, start, uu)
                if length < best_len - 1e-9:
                    best, best_len, improved = trial, length, True
    return best


def _greedy(uu: np.ndarray, su: np.ndarray) -> list[list[int]]:
    n, k = su.shape
    tours: list[list[int]] = [[] for _ in range(n)]
    lengths = [0.0] * n
    for g in np.argsort(-su.min(axis=0), kind="stable").tolist():  # farthest first
        best = None
        for j in range(n):
            new_len, pos = _cheapest_insertion(tours[j], g, su[j], uu)
            worst = max([new_len] + [lengths[i] for i in range(n) if i != j])
            key = (worst, new_len - lengths[j], j)
            if best is None or key < best[0]:
                best = (key, j, pos, new_len)
        _, j, pos, new_len = best
        tours[j].insert(pos, g)
        lengths[j] = new_len
    return tours


def _score(tours, su, uu) -> tuple[float, float]:
    lengths = [_length(t, su[j], uu) for j, t in enumerate(tours)]
    return max(lengths), sum(lengths)


def _improve(tours: list[list[int]], uu: np.ndarray, su: np.ndarray, rounds: int = 200):
    """Local search on the longest tour: relocate or swap while (longest, total) drops."""
    tours = [_two_opt(t, su[j], uu) for j, t in enumerate(tours)]
    score = _score(tours, su, uu)
    for _ in range(rounds):
        lengths = [_length(t, su[j], uu) for j, t in enumerate(tours)]
        long = int(np.argmax(lengths))
        best = None
        for g in tours[long]:
            rest = [x for x in tours[long] if x != g]
            for j in range(len(tours)):
                if j == long:
                    continue
                for h in [None, *tours[j]]:  # relocate g, or swap g with h
                    a = rest if h is None else _insert_best(rest, h, su[long], uu)
                    b = [x for x in tours[j] if x != h]
                    b = _insert_best(b, g, su[j], uu)
                    trial = list(tours)
                    trial[long] = _two_opt(a, su[long], uu)
                    trial[j] = _two_opt(b, su[j], uu)
                    s = _score(trial, su, uu)
                    if s < score and (best is None or s < best[0]):
                        best = (s, trial)
        if best is None:
            break
        score, tours = best
    return tours


RESTARTS = 8
"""Random initial splits the local search also starts from (the best result is kept)."""


def _random_split(k: int, n: int, rng: np.random.Generator) -> list[list[int]]:
    owner = rng.integers(0, n, k)
    return [np.flatnonzero(owner == j).tolist() for j in range(n)]


def _insert_best(order: list[int], g: int, start: np.ndarray, uu: np.ndarray) -> list[int]:
    _, pos = _cheapest_insertion(order, g, start, uu)
    return order[:pos] + [g] + order[pos:]


def assign_min_max(
    users_m: np.ndarray,
    starts_m: np.ndarray,
    rng: np.random.Generator,
    cfg: Config | None = None,
) -> FleetSchedule:
    """Split and order the GUs over the fleet (see the module docstring).

    Args:
        users_m: (K, 3) GU positions [m].
        starts_m: (N, 3) UAV starts [m].
        rng: the per-UAV scheduler's randomness.
        cfg: ``scheduler`` settings (default the paper's).

    Returns:
        The orders (GU indices into ``users_m``) and tour lengths.
    """
    from skytwin.scheduling import solve

    cfg = cfg or Config()
    users_m, starts_m = np.asarray(users_m, float), np.asarray(starts_m, float)
    uu, su = _dist(users_m, starts_m)
    starts = [_greedy(uu, su)] + [
        _random_split(len(users_m), len(starts_m), rng) for _ in range(RESTARTS)
    ]
    tours = min((_improve(t, uu, su) for t in starts), key=lambda t: _score(t, su, uu))
    orders, lengths = [], []
    for j, tour in enumerate(tours):
        if len(tour) > 1:
            res = solve(cfg.scheduler.method, users_m[tour], starts_m[j], rng, cfg.scheduler)
            sa = [tour[i] for i in res.order]
            if _length(sa, su[j], uu) < _length(tour, su[j], uu):
                tour = sa
        orders.append(tuple(int(g) for g in tour))
        lengths.append(_length(list(tour), su[j], uu))
    return FleetSchedule(tuple(orders), tuple(lengths))


def subset_path_lengths_m(users_m: np.ndarray, start_m: np.ndarray) -> np.ndarray:
    """(2^K,) the shortest open path from the start through each GU subset [m].

    Held-Karp over subsets: ``dp[S, c]`` the shortest path through S ending at c.
    """
    users_m = np.asarray(users_m, float)
    k = len(users_m)
    uu = np.linalg.norm(users_m[:, None, :] - users_m[None, :, :], axis=2)
    first = np.linalg.norm(users_m - np.asarray(start_m, float)[None, :], axis=1)
    dp = np.full((1 << k, k), np.inf)
    for c in range(k):
        dp[1 << c, c] = first[c]
    bits = 1 << np.arange(k)
    for mask in range(1, 1 << k):
        row = dp[mask]
        if not np.isfinite(row).any():
            continue
        free = np.flatnonzero((mask & bits) == 0)
        if not len(free):
            continue
        ext = (row[:, None] + uu[:, free]).min(axis=0)  # best end c for each new j
        targets = mask | bits[free]
        dp[targets, free] = np.minimum(dp[targets, free], ext)
    best = dp.min(axis=1)
    best[0] = 0.0
    return best


def exact_min_max(users_m: np.ndarray, starts_m: np.ndarray) -> float:
    """The optimal longest tour [m] over every split of the GUs (small K only).

    Raises:
        ValueError: for more than 14 GUs (3^K work).
    """
    users_m, starts_m = np.asarray(users_m, float), np.asarray(starts_m, float)
    k, n = len(users_m), len(starts_m)
    if k > 14:
        raise ValueError(f"exact_min_max: K = {k} GUs is too many (at most 14)")
    full = (1 << k) - 1
    costs = [subset_path_lengths_m(users_m, s) for s in starts_m]
    f = costs[0].copy()
    for j in range(1, n):
        g = np.empty_like(f)
        cj = costs[j]
        for mask in range(full + 1):
            best, sub = f[mask], mask  # T = {} first (UAV j idle)
            while sub:
                value = max(f[mask ^ sub], cj[sub])
                if value < best:
                    best = value
                sub = (sub - 1) & mask
            g[mask] = best
        f = g
    return float(f[full])
