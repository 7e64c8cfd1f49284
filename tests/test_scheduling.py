"""Schedulers: permutations, costs, the optimum, the paper's SA, determinism, the polish."""

import itertools
import math
import time
from dataclasses import replace

import numpy as np
import pytest

from skytwin.config import SchedulerConfig
from skytwin.scheduling import SOLVERS, ScheduleResult, path_cost_m, solve
from skytwin.scheduling.operators import operator_probabilities

START_M = np.array([10.0, 10.0, 20.0])
BASES = ("greedy", "random", "classic-sa", "adaptive-sa", "exact")
STOCHASTIC = ("random", "classic-sa", "adaptive-sa", "adaptive-sa+ls", "greedy+ls")


def users(k: int, seed: int) -> np.ndarray:
    xy = np.random.default_rng(seed).uniform(10.0, 990.0, size=(k, 2))
    return np.column_stack([xy, np.zeros(k)])


def brute_force_m(users_m: np.ndarray) -> float:
    perms = np.array(list(itertools.permutations(range(len(users_m)))))
    nodes = np.concatenate([np.broadcast_to(START_M, (len(perms), 1, 3)), users_m[perms]], 1)
    return float(np.linalg.norm(np.diff(nodes, axis=1), axis=2).sum(axis=1).min())


def test_path_cost_is_3d_open_path_closed_form():
    gus = np.array([[10.0, 10.0, 0.0], [40.0, 50.0, 0.0], [40.0, 50.0, 0.0]])
    # straight down 20 m, then a 30-40-50 triangle, then 0 m; no return to the start
    assert path_cost_m(gus, START_M, np.array([0, 1, 2])) == pytest.approx(70.0)
    assert path_cost_m(gus, START_M, np.array([1, 0, 2])) == pytest.approx(
        math.sqrt(30**2 + 40**2 + 20**2) + 50.0 + 50.0
    )


def test_path_cost_refuses_a_non_permutation():
    with pytest.raises(ValueError, match="permutation"):
        path_cost_m(users(3, 0), START_M, np.array([0, 0, 1]))


@pytest.mark.parametrize("method", list(SOLVERS))
@pytest.mark.parametrize("k", [0, 1, 2, 3, 6, 11])
def test_every_solver_returns_a_permutation_with_its_true_cost(method, k):
    gus = users(k, 100 + k)
    res = solve(method, gus, START_M, np.random.default_rng(k))
    assert isinstance(res, ScheduleResult) and res.method == method
    assert res.order.dtype.kind == "i"
    assert sorted(res.order.tolist()) == list(range(k))
    assert res.cost_m == pytest.approx(path_cost_m(gus, START_M, res.order), rel=1e-12, abs=1e-9)
    assert len(res.history_m) >= 1
    assert np.all(np.diff(res.history_m) <= 1e-9)  # best so far never rises
    assert res.history_m[-1] == pytest.approx(res.cost_m, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("k", range(1, 8))
def test_exact_equals_brute_force(k):
    for seed in range(4):
        gus = users(k, 1000 * k + seed)
        res = solve("exact", gus, START_M, np.random.default_rng(0))
        assert res.cost_m == pytest.approx(brute_force_m(gus), rel=1e-12)


def test_exact_is_fast_at_k12_and_refuses_k17():
    gus = users(12, 7)
    t0 = time.perf_counter()
    solve("exact", gus, START_M, np.random.default_rng(0))
    assert time.perf_counter() - t0 < 1.0
    with pytest.raises(ValueError, match="at most 16 users, got K = 17"):
        solve("exact", users(17, 0), START_M, np.random.default_rng(0))


def test_no_heuristic_beats_the_optimum():
    for seed in range(5):
        gus = users(9, seed)
        best = solve("exact", gus, START_M, np.random.default_rng(0)).cost_m
        for method in SOLVERS:
            cost = solve(method, gus, START_M, np.random.default_rng(seed)).cost_m
            assert cost >= best - 1e-9, method


def test_adaptive_sa_is_never_worse_than_its_greedy_start():
    for seed in range(25):
        gus = users(5 + seed, seed)
        greedy = solve("greedy", gus, START_M, np.random.default_rng(0)).cost_m
        res = solve("adaptive-sa", gus, START_M, np.random.default_rng(seed))
        assert res.cost_m <= greedy + 1e-9
        assert res.history_m[0] <= greedy + 1e-9
        assert len(res.history_m) == SchedulerConfig().iterations


def test_adaptive_sa_finds_the_optimum_at_k8_nearly_always():
    gaps = []
    for seed in range(15):
        gus = users(8, 500 + seed)
        opt = solve("exact", gus, START_M, np.random.default_rng(0)).cost_m
        gaps.append(solve("adaptive-sa", gus, START_M, np.random.default_rng(seed)).cost_m / opt)
    assert np.mean(gaps) < 1.01


@pytest.mark.parametrize("temperature", [2000.0, 1e-6])
def test_operator_probabilities_finite_and_normalised(temperature):
    cfg = SchedulerConfig()
    p = operator_probabilities(temperature, cfg.op_bias, cfg.op_sensitivity)
    assert p.shape == (3,) and np.all(np.isfinite(p)) and np.all(p >= 0)
    assert p.sum() == pytest.approx(1.0, abs=1e-12)


def test_operator_probabilities_limits_and_closed_form():
    cfg = SchedulerConfig()
    hot = operator_probabilities(2000.0, cfg.op_bias, cfg.op_sensitivity)
    cold = operator_probabilities(1e-6, cfg.op_bias, cfg.op_sensitivity)
    assert hot[2] == pytest.approx(1.0)  # reverse dominates when hot (largest alpha)
    assert cold == pytest.approx(np.array([3, 2, 1]) / 6, rel=1e-5)  # beta ratios when cold
    t = 1.5
    naive = np.array(
        [b * math.exp(a * t) for b, a in zip(cfg.op_bias, cfg.op_sensitivity, strict=True)]
    )
    got = operator_probabilities(t, cfg.op_bias, cfg.op_sensitivity)
    assert got == pytest.approx(naive / naive.sum(), rel=1e-12)
    rows = operator_probabilities(np.array([2000.0, 1.5, 1e-6]), cfg.op_bias, cfg.op_sensitivity)
    assert rows.shape == (3, 3) and rows[1] == pytest.approx(got)


@pytest.mark.parametrize("method", STOCHASTIC)
def test_same_seed_same_order(method):
    gus = users(14, 3)
    a = solve(method, gus, START_M, np.random.default_rng(42))
    b = solve(method, gus, START_M, np.random.default_rng(42))
    assert np.array_equal(a.order, b.order) and a.cost_m == b.cost_m
    assert np.array_equal(a.history_m, b.history_m)


def test_random_search_depends_on_the_seed_and_improves_with_iterations():
    gus = users(10, 4)
    orders = {
        tuple(solve("random", gus, START_M, np.random.default_rng(s)).order) for s in range(5)
    }
    assert len(orders) > 1
    res = solve("random", gus, START_M, np.random.default_rng(0))
    assert res.history_m[0] > res.history_m[-1]  # best of 1 vs best of 4000


@pytest.mark.parametrize("base", BASES)
def test_local_search_is_never_worse_than_its_base(base):
    for seed in range(6):
        gus = users(12, 40 + seed)
        plain = solve(base, gus, START_M, np.random.default_rng(seed))
        polished = solve(base + "+ls", gus, START_M, np.random.default_rng(seed))
        assert polished.cost_m <= plain.cost_m + 1e-9
        assert np.array_equal(polished.history_m[:-1], plain.history_m)


def test_adaptive_sa_ls_is_fast_at_k50():
    gus = users(50, 9)
    times = []
    for seed in range(3):
        t0 = time.perf_counter()
        solve("adaptive-sa+ls", gus, START_M, np.random.default_rng(seed))
        times.append(time.perf_counter() - t0)
    assert min(times) < 0.3  # target 0.1 s; the benchmark measures it, this guards regressions


def test_iterations_setting_is_honoured():
    cfg = replace(SchedulerConfig(), iterations=0)
    gus = users(6, 1)
    for method in ("random", "classic-sa", "adaptive-sa"):
        res = solve(method, gus, START_M, np.random.default_rng(0), cfg)
        assert len(res.history_m) == 1
    cfg = replace(SchedulerConfig(), iterations=123)
    assert len(solve("classic-sa", gus, START_M, np.random.default_rng(0), cfg).history_m) == 123


def test_unknown_method_names_it_and_lists_the_allowed():
    with pytest.raises(ValueError, match="'annealing'.*adaptive-sa.*exact\\+ls"):
        solve("annealing", users(3, 0), START_M, np.random.default_rng(0))


@pytest.mark.parametrize(
    "gus, start",
    [
        (np.zeros((3, 2)), START_M),
        (np.zeros((3, 3)), np.zeros(2)),
        (np.array([[np.nan, 0.0, 0.0]]), START_M),
    ],
)
def test_bad_positions_raise(gus, start):
    with pytest.raises(ValueError, match="users_m|start_m"):
        solve("greedy", gus, start, np.random.default_rng(0))
