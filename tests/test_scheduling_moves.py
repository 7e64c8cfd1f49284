"""Operator deltas and the local-search neighbourhoods against brute-force recomputation."""

import numpy as np
import pytest

from skytwin.scheduling.cost import order_to_path, padded_distances_m, padded_path_cost_m
from skytwin.scheduling.local_search import (
    apply_block_move,
    best_or_opt,
    best_two_opt,
    double_bridge,
    polish,
    reorder,
)
from skytwin.scheduling.operators import APPLIES, DELTAS, INSERT, OPERATOR_NAMES

START_M = np.array([10.0, 10.0, 20.0])


def instance(k: int, seed: int):
    rng = np.random.default_rng(seed)
    gus = np.column_stack([rng.uniform(10, 990, size=(k, 2)), np.zeros(k)])
    return padded_distances_m(gus, START_M), order_to_path(rng.permutation(k)).tolist(), rng


@pytest.mark.parametrize("op", range(3), ids=OPERATOR_NAMES)
def test_operator_delta_equals_recomputed_change(op):
    for k in (2, 3, 4, 9):
        d, path, rng = instance(k, 10 * op + k)
        dl = d.tolist()
        for _ in range(200):
            i, j = (int(x) for x in rng.choice(np.arange(1, k + 1), size=2, replace=False))
            if op != INSERT:
                i, j = min(i, j), max(i, j)
            before = padded_path_cost_m(d, path)
            delta = DELTAS[op](dl, path, i, j)
            APPLIES[op](path, i, j)
            assert sorted(path) == list(range(k + 2)) and path[0] == 0 and path[-1] == k + 1
            assert padded_path_cost_m(d, path) - before == pytest.approx(delta, abs=1e-7)


def test_insert_lands_at_the_target_position():
    path = [0, 1, 2, 3, 4, 5]
    APPLIES[INSERT](path, 1, 3)
    assert path == [0, 2, 3, 1, 4, 5]


def _all_block_moves(p, k):
    for size in range(1, min(3, k - 1) + 1):
        for start in range(1, k - size + 2):
            for edge in range(k + 1):
                if not start - 1 <= edge <= start + size - 1:
                    for rev in (False, True):
                        yield apply_block_move(p, start, size, edge, rev)


@pytest.mark.parametrize("k", [2, 3, 5, 7])
def test_vectorised_neighbourhoods_match_brute_force(k):
    for seed in range(10):
        d, path, _ = instance(k, seed)
        p = np.asarray(path)
        base = padded_path_cost_m(d, p)
        gain2, i, j = best_two_opt(reorder(d, p))
        flips = [
            np.r_[p[:a], p[a : b + 1][::-1], p[b + 1 :]]
            for a in range(1, k + 1)
            for b in range(a + 1, k + 1)
        ]
        assert gain2 == pytest.approx(min(padded_path_cost_m(d, q) for q in flips) - base)
        flipped = np.r_[p[:i], p[i : j + 1][::-1], p[j + 1 :]]
        assert padded_path_cost_m(d, flipped) - base == pytest.approx(gain2)
        gain3, move = best_or_opt(reorder(d, p))
        moved = [padded_path_cost_m(d, q) - base for q in _all_block_moves(p, k)]
        assert gain3 == pytest.approx(min(moved))
        assert padded_path_cost_m(d, apply_block_move(p, *move)) - base == pytest.approx(gain3)


def test_polish_reaches_a_two_opt_local_optimum_and_never_lengthens():
    for seed in range(5):
        d, path, rng = instance(25, seed)
        out = polish(d, path)
        assert sorted(out) == sorted(path)
        assert padded_path_cost_m(d, out) <= padded_path_cost_m(d, path)
        assert best_two_opt(reorder(d, np.asarray(out)))[0] >= -1e-9
        kicked = double_bridge(out, rng)
        assert sorted(kicked) == sorted(out) and kicked[0] == 0 and kicked[-1] == 26
