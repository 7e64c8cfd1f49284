"""Simulated annealing over user orders: the paper's Algorithm 1 and the classic baseline.

Both variants share one loop (:func:`anneal`): propose a neighbour with an operator,
accept it if it is shorter or with the Metropolis probability exp(-delta / T), keep the
best order seen, and cool T <- T * C_r after every iteration. Iteration i (0-based) runs
at T = T0 * C_r**i. All random numbers (operator, positions, acceptance draws) are
drawn up front from the ``rng``, so the loop itself is cheap Python on O(1) deltas.

- ``adaptive-sa`` (the paper's): nearest-greedy start; the operator is drawn each
  iteration with P(o | T) of :func:`~skytwin.scheduling.operators.operator_probabilities`.
  At the paper's settings (T0 = 2000 m, alpha = 1.0 / 1.1 / 1.2) reverse-subsequence
  is chosen almost surely while T > ~50 m, and the odds tend to beta = 3 : 2 : 1
  (swap favoured) as T -> 0.
- ``classic-sa``: uniformly random start, swap only, same T0, C_r and I_max.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.config import SchedulerConfig
from skytwin.scheduling.baselines import greedy_path
from skytwin.scheduling.cost import padded_path_cost_m
from skytwin.scheduling.operators import APPLIES, DELTAS, INSERT, SWAP, operator_probabilities


def temperatures(cfg: SchedulerConfig) -> np.ndarray:
    """(I,) temperature of each iteration, T0 * C_r**i, floored at the smallest float."""
    temps = cfg.t0 * cfg.cooling ** np.arange(cfg.iterations, dtype=float)
    return np.maximum(temps, np.finfo(float).tiny)


def draw_positions(k: int, n: int, rng: np.random.Generator) -> tuple[list[int], list[int]]:
    """Two lists of n distinct path positions in 1..k each (k >= 2), in drawn order."""
    first = rng.integers(1, k + 1, size=n)
    second = rng.integers(1, k, size=n)
    second += second >= first
    return first.tolist(), second.tolist()


def anneal(
    d: list[list[float]],
    path: list[int],
    ops: list[int],
    positions: tuple[list[int], list[int]],
    accept_u: list[float],
    temps: list[float],
) -> tuple[list[int], list[float]]:
    """Run the annealing loop from ``path`` (modified in place).

    Args:
        d: padded distance matrix [m] as nested lists.
        path: padded node path to start from (K >= 2 users).
        ops: (I,) operator index per iteration (SWAP, INSERT or REVERSE).
        positions: two (I,) lists of distinct path positions in 1..K.
        accept_u: (I,) uniform draws in [0, 1) for the Metropolis test.
        temps: (I,) temperature per iteration [m].

    Returns:
        ``(best_path, history_m)``: the shortest path seen and the best length after
        each iteration (length I).
    """
    current = best = sum(d[a][b] for a, b in zip(path, path[1:], strict=False))
    best_path, history = path[:], []
    for op, i, j, u, temp in zip(ops, *positions, accept_u, temps, strict=True):
        if op != INSERT and i > j:
            i, j = j, i
        delta = DELTAS[op](d, path, i, j)
        if delta < 0.0 or u < math.exp(-delta / temp):
            APPLIES[op](path, i, j)
            current += delta
            if current < best:
                best, best_path = current, path[:]
        history.append(best)
    return best_path, history


def _run(
    dist_m: np.ndarray,
    path: list[int],
    ops: np.ndarray,
    rng: np.random.Generator,
    temps: np.ndarray,
) -> tuple[list[int], list[float]]:
    """Draw positions and acceptance numbers, then anneal; trivial for K < 2."""
    k, n = len(path) - 2, len(ops)
    if k < 2 or n == 0:
        return path, [padded_path_cost_m(dist_m, path)] * max(n, 1)
    positions = draw_positions(k, n, rng)
    accept_u = rng.random(n).tolist()
    return anneal(dist_m.tolist(), path, ops.tolist(), positions, accept_u, temps.tolist())


def draw_operators(temps: np.ndarray, cfg: SchedulerConfig, rng: np.random.Generator) -> np.ndarray:
    """(I,) operator per iteration drawn from P(o | T_i) (inverse-CDF sampling)."""
    cdf = np.cumsum(operator_probabilities(temps, cfg.op_bias, cfg.op_sensitivity), axis=1)
    u = rng.random(len(temps))
    return np.minimum((u[:, None] >= cdf).sum(axis=1), 2)


def adaptive_sa(
    dist_m: np.ndarray, rng: np.random.Generator, cfg: SchedulerConfig
) -> tuple[list[int], list[float]]:
    """The paper's Algorithm 1 on a padded distance matrix; returns (path, history_m)."""
    temps = temperatures(cfg)
    ops = draw_operators(temps, cfg, rng)
    return _run(dist_m, greedy_path(dist_m), ops, rng, temps)


def classic_sa(
    dist_m: np.ndarray, rng: np.random.Generator, cfg: SchedulerConfig
) -> tuple[list[int], list[float]]:
    """Classic SA: random start, swap only; returns (path, history_m)."""
    k = len(dist_m) - 2
    path = [0, *(rng.permutation(k) + 1).tolist(), k + 1]
    temps = temperatures(cfg)
    return _run(dist_m, path, np.full(len(temps), SWAP), rng, temps)
