"""Local-search polish beyond the paper: 2-opt and or-opt, iterated with kicks.

Works on a padded node path (see :mod:`skytwin.scheduling.cost`): both ends fixed,
the dummy end at distance 0 from everything, so an open path needs no special cases.
Each pass evaluates the whole 2-opt neighbourhood (reverse p[i..j]) as one numpy
array and applies its best improving move; only when there is none it evaluates the
whole or-opt neighbourhood (move a block of 1..3 consecutive users, forwards or
reversed, into any other edge) the same way. It stops when no move shortens the path
by more than ``TOL_M`` (:func:`polish`).

:func:`iterated_polish` (what ``<method>+ls`` runs) then repeats ``ILS_KICKS`` times:
perturb the best path with a random double-bridge kick (cut it into A B C D after the
start, reconnect as A C B D, a move 2-opt and or-opt cannot undo in one step),
polish again, and keep the result only if it is shorter (iterated local search,
Lourenco, Martin and Stuetzle). The output is never longer than the input.
Our choice where docs/design.md is silent: a plain 2-opt / or-opt local optimum left
0.7 % (K = 20) and 2.7 % (K = 50) on the table in ``benchmarks/scheduling.py``; the
kicks bring it well under the targets (0.5 % and 3 %) in well under 100 ms.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from skytwin.scheduling.cost import padded_path_cost_m

TOL_M = 1e-9
MAX_BLOCK = 3
ILS_KICKS = 30


@lru_cache(maxsize=256)
def _forbidden(rows: int, cols: int, lo: int, hi: int) -> np.ndarray:
    """(rows, cols) read-only array, +inf where lo <= col - row <= hi, else 0."""
    band = np.arange(cols)[None, :] - np.arange(rows)[:, None]
    out = np.where((band >= lo) & (band <= hi), np.inf, 0.0)
    out.setflags(write=False)
    return out


def reorder(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(K + 2, K + 2) distances between path positions: ``dp[a, b] = d[p[a], p[b]]``."""
    return d[p][:, p]


def best_two_opt(dp: np.ndarray) -> tuple[float, int, int]:
    """Best reversal of p[i..j] (1 <= i < j <= K) from position distances ``dp``.

    Returns:
        ``(delta_m, i, j)``.
    """
    k = len(dp) - 2
    edge = np.diagonal(dp, 1)  # edge[t] = |p[t] p[t+1]|
    gain = dp[:k, 1 : k + 1] + dp[1 : k + 1, 2:]  # new edges (i-1, j) and (i, j+1)
    gain -= edge[:k, None] + edge[None, 1:]
    gain += _forbidden(k, k, -k, 0)  # only i < j
    a, b = divmod(int(gain.argmin()), k)
    return float(gain[a, b]), a + 1, b + 1


def _block_moves(dp: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Deltas [m] of moving block p[s..s+size-1] into edge (p[t], p[t+1]).

    Returns:
        ``(forwards, reversed)``, each (S, K + 1): row s - 1, column t. Edges that touch
        the block (t in s-1 .. s+size-1) are +inf.
    """
    k, n_starts = len(dp) - 2, len(dp) - 1 - size
    edge = np.diagonal(dp, 1)
    removal = edge[:n_starts] + edge[size : k + 1] - np.diagonal(dp, size + 1)[:n_starts]
    base = edge[None, :] + removal[:, None] - _forbidden(n_starts, k + 1, 0, size)
    fwd = dp[1 : n_starts + 1, : k + 1] + dp[size : k + 1, 1:] - base  # dp is symmetric
    rev = dp[size : k + 1, : k + 1] + dp[1 : n_starts + 1, 1:] - base
    return fwd, rev


def best_or_opt(dp: np.ndarray) -> tuple[float, tuple[int, int, int, bool]]:
    """Best block move from position distances: ``(delta_m, (start, size, edge, reversed))``."""
    best = (np.inf, (0, 0, 0, False))
    for size in range(1, min(MAX_BLOCK, len(dp) - 3) + 1):
        for rev, deltas in enumerate(_block_moves(dp, size)):
            s, t = divmod(int(deltas.argmin()), deltas.shape[1])
            if deltas[s, t] < best[0]:
                best = (float(deltas[s, t]), (s + 1, size, t, bool(rev)))
    return best


def apply_block_move(p: np.ndarray, start: int, size: int, edge: int, rev: bool) -> np.ndarray:
    """Path with block p[start..start+size-1] moved into edge (p[edge], p[edge+1])."""
    block = p[start : start + size][::-1] if rev else p[start : start + size]
    rest = np.concatenate([p[:start], p[start + size :]])
    cut = edge + 1 if edge < start else edge + 1 - size
    return np.concatenate([rest[:cut], block, rest[cut:]])


def polish(dist_m: np.ndarray, path: list[int], max_moves: int = 100_000) -> list[int]:
    """Best-improvement 2-opt, and or-opt where 2-opt is stuck, until neither improves.

    Args:
        dist_m: (K + 2, K + 2) padded distance matrix [m].
        path: padded node path to improve.
        max_moves: safety cap on the number of moves applied.

    Returns:
        The locally optimal padded path (a new list).
    """
    p = np.asarray(path, dtype=int)
    if len(p) < 4:
        return p.tolist()
    for _ in range(max_moves):
        dp = reorder(dist_m, p)
        gain, i, j = best_two_opt(dp)
        if gain < -TOL_M:
            p = np.concatenate([p[:i], p[i : j + 1][::-1], p[j + 1 :]])
            continue
        gain, move = best_or_opt(dp)  # only at a 2-opt local optimum: or-opt is dearer
        if gain >= -TOL_M:
            break
        p = apply_block_move(p, *move)
    return p.tolist()


def double_bridge(path: list[int], rng: np.random.Generator) -> list[int]:
    """Padded path A B C D -> A C B D with random cuts (K >= 3; A holds the start)."""
    k = len(path) - 2
    a, b, c = np.sort(rng.choice(np.arange(1, k + 1), size=3, replace=False)).tolist()
    return path[:a] + path[b:c] + path[a:b] + path[c:]


def iterated_polish(
    dist_m: np.ndarray, path: list[int], rng: np.random.Generator, kicks: int | None = None
) -> list[int]:
    """:func:`polish`, then ``kicks`` rounds of double-bridge kick + polish, keeping the best.

    Args:
        dist_m: (K + 2, K + 2) padded distance matrix [m].
        path: padded node path to improve.
        rng: source of the kick positions.
        kicks: number of kicks, ``ILS_KICKS`` by default (none for K < 4).

    Returns:
        The best padded path found (a new list), never longer than ``path``.
    """
    best = polish(dist_m, path)
    best_m = padded_path_cost_m(dist_m, best)
    n_kicks = ILS_KICKS if kicks is None else kicks
    for _ in range(n_kicks if len(path) >= 6 else 0):
        cand = polish(dist_m, double_bridge(best, rng))
        cand_m = padded_path_cost_m(dist_m, cand)
        if cand_m < best_m - TOL_M:
            best, best_m = cand, cand_m
    return best
