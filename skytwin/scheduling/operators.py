"""Neighbourhood operators of the paper's Algorithm 1 and their temperature-dependent odds.

The operators act in place on a padded node path ``p`` (a Python list, see
:mod:`skytwin.scheduling.cost`) at path positions ``1 <= i, j <= K``; ``p[0]`` (the start)
and ``p[K + 1]`` (the dummy end) never move, so every position has neighbours. Each
operator has an O(1) *delta* (the change in path length) so that the annealing loop
never recomputes a whole path:

- ``swap(i, j)``, i < j: exchange the users at positions i and j.
- ``insert(i, j)``, i != j: take the user at position i out and put it back so that it
  lands at position j (the paper's insert-move).
- ``reverse(i, j)``, i < j: reverse the sub-sequence p[i..j] (the paper's
  reverse-subsequence; a 2-opt move on the open path).

Distances are symmetric, so only the edges at the ends of a moved block change.
"""

from __future__ import annotations

import numpy as np

SWAP, INSERT, REVERSE = 0, 1, 2
OPERATOR_NAMES = ("swap", "insert-move", "reverse-subsequence")


def operator_probabilities(
    temperature: float | np.ndarray,
    bias: tuple[float, float, float],
    sensitivity: tuple[float, float, float],
) -> np.ndarray:
    """P(o | T) = beta_o exp(alpha_o T) / sum_o' beta_o' exp(alpha_o' T), computed stably.

    The naive formula overflows at the paper's T0 = 2000 (exp(2400) = inf), so this is
    a softmax over the logits ``log beta_o + alpha_o T`` with the largest logit
    subtracted first.

    Args:
        temperature: scalar or (I,) temperatures T.
        bias: beta_o for swap, insert-move, reverse (all > 0).
        sensitivity: alpha_o for swap, insert-move, reverse.

    Returns:
        (3,) for a scalar T, else (I, 3): probabilities, finite, each row summing to 1.
    """
    temps = np.asarray(temperature, dtype=float)
    logits = np.log(np.asarray(bias, dtype=float)) + temps[..., None] * np.asarray(sensitivity)
    logits -= logits.max(axis=-1, keepdims=True)
    weights = np.exp(logits)
    return weights / weights.sum(axis=-1, keepdims=True)


def reverse_delta(d: list[list[float]], p: list[int], i: int, j: int) -> float:
    """Length change [m] of reversing p[i..j], i < j."""
    return d[p[i - 1]][p[j]] + d[p[i]][p[j + 1]] - d[p[i - 1]][p[i]] - d[p[j]][p[j + 1]]


def swap_delta(d: list[list[float]], p: list[int], i: int, j: int) -> float:
    """Length change [m] of swapping positions i < j."""
    if j == i + 1:
        return reverse_delta(d, p, i, j)
    a, b = p[i], p[j]
    pa, na, pb, nb = p[i - 1], p[i + 1], p[j - 1], p[j + 1]
    added = d[pa][b] + d[b][na] + d[pb][a] + d[a][nb]
    return added - d[pa][a] - d[a][na] - d[pb][b] - d[b][nb]


def insert_delta(d: list[list[float]], p: list[int], i: int, j: int) -> float:
    """Length change [m] of moving the user at position i to position j, i != j."""
    x, a, b = p[i], p[i - 1], p[i + 1]
    removal = d[a][b] - d[a][x] - d[x][b]
    u, v = (p[j], p[j + 1]) if i < j else (p[j - 1], p[j])
    return removal + d[u][x] + d[x][v] - d[u][v]


def apply_swap(p: list[int], i: int, j: int) -> None:
    """Swap positions i and j of p in place."""
    p[i], p[j] = p[j], p[i]


def apply_insert(p: list[int], i: int, j: int) -> None:
    """Move the entry at position i of p to position j in place."""
    p.insert(j, p.pop(i))


def apply_reverse(p: list[int], i: int, j: int) -> None:
    """Reverse p[i..j] in place, i < j."""
    p[i : j + 1] = p[i : j + 1][::-1]


DELTAS = (swap_delta, insert_delta, reverse_delta)
APPLIES = (apply_swap, apply_insert, apply_reverse)
