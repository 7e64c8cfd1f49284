"""The fleet: one UAV is the single-UAV flight, separation holds, the twin is shared,
the fleet schedule is near the exact optimum, and the PettingZoo API test passes."""

import itertools
import math
import re

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.evaluate import HELDOUT_SEED_BASE, evaluate, fly_points
from skytwin.fleet.assign import assign_min_max, exact_min_max, subset_path_lengths_m
from skytwin.fleet.core import Fleet, fly_fleet
from skytwin.fleet.separation import min_distance_m, separation_m, start_positions_m
from skytwin.methods import get_method, with_shield
from skytwin.scheduling.cost import path_cost_m
from skytwin.world.city import scene_from_seed


# -- one UAV --------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["dt-td3-ego-mix", "planner-twin", "dt-td3-map-narrow"])
def test_a_fleet_of_one_flies_exactly_the_single_uav_mission(method):
    single = evaluate(method, Config(), [0, 1], workers=1, lower_bound=False)["scenarios"]
    fleet = fly_points([(method, Config())], [0, 1], workers=1, fleet=True)[0]
    for a, b in zip(single, fleet, strict=True):
        assert {k: b[k] for k in a} == a
        assert b["uav_crashes"] == 0 and 0 < b["building_cells_known_share"] <= 1


# -- separation ------------------------------------------------------------------------
def test_min_distance_matches_dense_sampling():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 20001)[:, None]
    for _ in range(200):
        pa, qa, pb, qb = rng.uniform(0, 100, (4, 3))
        sampled = np.linalg.norm((pa + t * (qa - pa)) - (pb + t * (qb - pb)), axis=1).min()
        assert min_distance_m(pa, qa, pb, qb) == pytest.approx(sampled, abs=1e-3)
        assert min_distance_m(pa, qa, pb, qb) <= sampled + 1e-12


def _random_fleet_min_gap(method, n, seed, slots=40):
    """Fly a fleet with uniform random actions; the least pair distance of any slot."""
    cfg = Config().override({"fleet.n_uavs": n, "fleet.start_spacing_m": 11.0})
    fleet = Fleet(method, cfg, with_policies=False)
    rng = np.random.default_rng(seed)
    obs = fleet.reset(scene_from_seed(cfg, HELDOUT_SEED_BASE + seed), seed)
    least, vetoed = math.inf, 0
    for _ in range(slots):
        before = {k: fleet.position(k) for k in range(n)}
        steps = fleet.step({k: rng.uniform(-1, 1, 3).astype(np.float32) for k in obs})
        obs = {k: s[0] for k, s in steps.items() if not (s[2] or s[3])}
        after = {k: fleet.position(k) for k in range(n)}
        for a, b in itertools.combinations(range(n), 2):
            least = min(least, min_distance_m(before[a], after[a], before[b], after[b]))
        vetoed += sum(s[4]["averted"] for s in steps.values())
        if not obs:
            break
    return least, vetoed, separation_m(cfg)


@pytest.mark.parametrize("mode", ["twin", "strict"])
@pytest.mark.parametrize("n", [2, 4])
def test_no_executed_pair_of_moves_violates_the_separation(mode, n):
    method = with_shield(get_method("dt-td3-ego"), mode)
    for seed in range(3):
        least, vetoed, sep = _random_fleet_min_gap(method, n, seed)
        assert least >= sep - 1e-9
        assert vetoed > 0


def test_without_the_twin_uavs_come_closer_than_the_separation():
    method = get_method("td3-ego")  # snapshot: no DT server, no fleet veto
    gaps = [_random_fleet_min_gap(method, 4, seed)[0] for seed in range(3)]
    assert min(gaps) < separation_m(Config())


def test_starts_are_apart_and_uav_0_starts_where_the_single_uav_does():
    cfg = Config().override({"fleet.n_uavs": 4})
    starts = start_positions_m(cfg)
    assert starts[0].tolist() == list(cfg.uav.start_m)
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=2)[np.triu_indices(4, 1)]
    assert gaps.min() > separation_m(cfg)


# -- the shared twin -------------------------------------------------------------------
def test_a_shared_twin_is_one_map_and_knows_what_any_uav_sensed():
    cfg = Config().override({"fleet.n_uavs": 3})
    method = get_method("planner-twin")
    scene = scene_from_seed(cfg, HELDOUT_SEED_BASE + 2)
    shared = Fleet(method, cfg)
    m_shared = fly_fleet(shared, scene, seed=2)
    twins = {id(env.unwrapped.sim.twin) for env in shared.envs.values()}
    assert len(twins) == 1
    private = Fleet(method, cfg.override({"fleet.shared_twin": False}))
    m_private = fly_fleet(private, scene, seed=2)
    assert len({id(env.unwrapped.sim.twin) for env in private.envs.values()}) == 3
    # with one map every UAV knows the union: per-UAV share == fleet share
    assert m_shared["building_cells_known_share_per_uav"] == pytest.approx(
        m_shared["building_cells_known_share"]
    )
    assert m_private["building_cells_known_share_per_uav"] < m_private["building_cells_known_share"]
    assert m_shared["gus_served"] == m_private["gus_served"] == 10
    assert sorted(g for o in shared.orders for g in o) == list(range(10))


# -- scheduling ------------------------------------------------------------------------
def test_subset_paths_and_the_exact_split_match_brute_force():
    rng = np.random.default_rng(3)
    users = np.column_stack([rng.uniform(0, 1000, (6, 2)), np.zeros(6)])
    starts = np.array([[10.0, 10.0, 20.0], [22.0, 10.0, 20.0]])
    sub = subset_path_lengths_m(users, starts[0])
    for mask in (0b111111, 0b010110, 0b000001):
        idx = [i for i in range(6) if mask >> i & 1]
        best = min(
            path_cost_m(users[idx], starts[0], np.array(p))
            for p in itertools.permutations(range(len(idx)))
        )
        assert sub[mask] == pytest.approx(best)
    costs = [subset_path_lengths_m(users, s) for s in starts]
    brute = min(max(costs[0][m], costs[1][63 ^ m]) for m in range(64))
    assert exact_min_max(users, starts) == pytest.approx(brute)


@pytest.mark.parametrize("n, k", [(2, 8), (3, 9), (4, 10)])
def test_the_fleet_schedule_covers_every_gu_once_near_the_optimum(n, k):
    rng = np.random.default_rng([n, k])
    starts = start_positions_m(Config().override({"fleet.n_uavs": n}))
    gaps = []
    for i in range(4):
        users = np.column_stack([rng.uniform(0, 1000, (k, 2)), np.zeros(k)])
        fs = assign_min_max(users, starts, np.random.default_rng(i))
        assert sorted(g for o in fs.orders for g in o) == list(range(k))
        for j, order in enumerate(fs.orders):
            if order:
                assert fs.lengths_m[j] == pytest.approx(
                    path_cost_m(users[list(order)], starts[j], np.arange(len(order)))
                )
        best = exact_min_max(users, starts)
        assert fs.longest_m >= best - 1e-6
        gaps.append(fs.longest_m / best - 1)
    assert max(gaps) <= 0.05


# -- PettingZoo --------------------------------------------------------------------------
def test_the_pettingzoo_env_passes_the_parallel_api_test():
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test

    from skytwin.fleet.marl import FleetParallelEnv

    cfg = Config().override({"fleet.n_uavs": 3, "slot.max_slots": 25})
    parallel_api_test(FleetParallelEnv("dt-td3-ego-safe", cfg), num_cycles=100)


# -- commands ----------------------------------------------------------------------------
def test_mission_and_evaluate_fly_a_fleet(tmp_path):
    import json

    from PIL import Image
    from typer.testing import CliRunner

    from skytwin.jobs.cli import app

    runner = CliRunner()
    args = ["--method", "planner-twin", "--uavs", "2", "--set", "mission.n_users=4"]
    out = tmp_path / "m"
    result = runner.invoke(app, ["mission", *args, "--out", str(out), "--animate"])
    assert result.exit_code == 0, result.output
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["n_uavs"] == 2 and len(saved["metrics"]["per_uav"]) == 2
    assert sorted(g for o in saved["orders"] for g in o) == [0, 1, 2, 3]
    assert saved["metrics"]["completed"] and saved["metrics"]["uav_crashes"] == 0
    frames = Image.open(out / "mission.gif").n_frames
    assert frames >= 2 and "drawing mission.gif: 100%" in result.stderr  # its progress
    assert re.search(r" (\d+)/\1 \[", result.stderr)  # every frame of the bar drawn
    assert Image.open(out / "trajectory_2d.png").size[0] > 200
    assert "twin_map.png" in saved["files"] and Image.open(out / "twin_map.png").size[0] > 200
    result = runner.invoke(app, ["evaluate", *args, "--seeds", "0:2", "--workers", "1"])
    assert result.exit_code == 0 and "UAV-UAV crashes 0" in result.output


def test_the_fleet_figure_writes_its_points_and_picture(tmp_path, monkeypatch):
    from skytwin.experiments.common import Budget
    from skytwin.experiments.figures import fig_fleet

    monkeypatch.setattr(fig_fleet, "FLEET_SIZES", (1, 2))
    monkeypatch.setattr(fig_fleet, "USERS", (4,))
    rows = fig_fleet.run(Config(), tmp_path, Budget(scenarios=2, workers=1))
    keys = [(r["method"], r["n_uavs"], r["twin"]) for r in rows]
    assert keys == [
        (m, n, t)
        for m in fig_fleet.methods()
        for n, t in ((1, "shared"), (2, "shared"), (2, "private"))
    ]
    for r in rows:
        assert r["missions"] == 2 and r["uav_crashes"] == 0
        assert 0 < r["known_share_per_uav_mean"] <= r["known_share_mean"] + 1e-12
    private = [r for r in rows if r["twin"] == "private"]
    assert all("private_minus_shared_s" in r for r in private)
    assert fig_fleet.plot(rows, tmp_path).stat().st_size > 0
    assert (tmp_path / "fig_fleet.csv").exists()
