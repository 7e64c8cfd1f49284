"""Held-out evaluation: seed parsing, scenario configs, aggregation, a real 3-scenario run."""

import math

import numpy as np
import pytest

from skytwin.agents import save_policy
from skytwin.config import Config, ConfigError
from skytwin.evaluate import (
    HELDOUT_SEED_BASE,
    aggregate,
    evaluate,
    parse_seeds,
    scenario_config,
)
from skytwin.methods import MethodError, get_method
from skytwin.world.city import SceneGenerationError

AGG_KEYS = {
    "completion_rate",
    "mission_time_s_mean",
    "served_mean",
    "averted_mean",
    "crashes_total",
    "path_length_m_mean",
    "missions",
}


def test_parse_seeds():
    assert parse_seeds("0:100") == range(0, 100)
    assert parse_seeds("7") == range(7, 8)
    for bad in ("5:5", "3:1", "a:b", "-1:4", "1:2:3"):
        with pytest.raises(ValueError, match="A:B"):
            parse_seeds(bad)


def test_scenario_config_sets_only_what_is_given():
    cfg = scenario_config(users=4, buildings=3, data_mbit=2.5)
    assert (cfg.mission.n_users, cfg.city.n_buildings, cfg.mission.data_mbit) == (4, 3, 2.5)
    assert cfg.city.obstacle_ratio is None
    assert scenario_config().mission == Config().mission
    assert scenario_config(obstacle_ratio=0.03).city.obstacle_ratio == 0.03
    with pytest.raises(ValueError, match="not both"):
        scenario_config(buildings=3, obstacle_ratio=0.02)
    with pytest.raises(ConfigError):
        scenario_config(users=0)


def _row(completed, time_s, served, averted, crashes, path):
    return {
        "completed": completed,
        "mission_time_s": time_s,
        "gus_served": served,
        "averted_collisions": averted,
        "crashes": crashes,
        "path_length_m": path,
        "slots": 10,
        "episode_return": 1.0,
    }


def test_aggregate_by_hand():
    rows = [
        _row(True, 60.0, 10, 2, 0, 1000.0),
        _row(True, 90.0, 10, 0, 0, 2000.0),
        _row(False, None, 7, 4, 3, 3000.0),
        _row(False, None, 9, 0, 0, 600.0),
    ]
    agg = aggregate(rows)
    assert set(agg) >= AGG_KEYS
    assert agg["completion_rate"] == 0.5
    assert agg["crash_free_rate"] == 0.75
    assert agg["mission_time_s_mean"] == 75.0  # completed missions only
    assert agg["served_mean"] == 9.0
    assert agg["averted_mean"] == 1.5
    assert agg["crashes_total"] == 3
    assert agg["path_length_m_mean"] == 1650.0
    assert agg["missions"] == 4
    assert aggregate([_row(False, None, 0, 0, 1, 0.0)])["mission_time_s_mean"] is None


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory):
    """An untrained ego policy file (fast to fly), written by save_policy."""
    from skytwin.agents.td3 import TD3Agent
    from skytwin.env.factory import make_env

    env = make_env(get_method("dt-td3-ego"), Config())
    agent = TD3Agent(env.observation_space, env.action_space, preset="mlp", seed=3)
    path = tmp_path_factory.mktemp("pol") / "p.pt"
    save_policy(agent, path, {"note": "untrained"})
    return path


def test_evaluate_three_scenarios_in_parallel_matches_serial(tiny_policy):
    small = scenario_config(Config().override({"slot.max_slots": 40}), users=3, buildings=4)
    par = evaluate("dt-td3-ego", small, range(3), tiny_policy, workers=2)
    ser = evaluate("dt-td3-ego", small, range(3), tiny_policy, workers=1)
    assert set(par["aggregate"]) >= AGG_KEYS
    assert par["aggregate"]["missions"] == 3
    assert [r["seed"] for r in par["scenarios"]] == [HELDOUT_SEED_BASE + i for i in range(3)]
    assert par["scenarios"] == ser["scenarios"]  # deterministic, order kept
    for row in par["scenarios"]:
        assert 0 <= row["gus_served"] <= 3
        assert row["completed"] == (row["gus_served"] == 3 and row["crashes"] == 0)
        assert (row["mission_time_s"] is None) == (not row["completed"])
        assert math.isfinite(row["path_length_m"])


def test_evaluate_errors(tmp_path, tiny_policy):
    with pytest.raises(MethodError, match="unknown method"):
        evaluate("sac", Config(), range(1))
    with pytest.raises(MethodError, match="no such file"):
        evaluate("dt-td3", Config(), range(1), tmp_path / "missing.pt")
    crowded = scenario_config(buildings=400)
    with pytest.raises(SceneGenerationError):
        evaluate("dt-td3-ego", crowded, range(1), tiny_policy)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(MethodError, match="corrupt"):
        evaluate("dt-td3-ego", Config(), range(1), bad)


def test_policy_file_round_trip(tiny_policy):
    from skytwin.agents.policies import load_agent_policy

    a = load_agent_policy(tiny_policy)
    b = load_agent_policy(tiny_policy)
    obs = np.random.default_rng(0).uniform(-1, 1, a.obs_shape).astype(np.float32)
    np.testing.assert_array_equal(a.act(obs), b.act(obs))
    assert a.act(obs).shape == (3,) and np.all(np.abs(a.act(obs)) <= 1)
    with pytest.raises(MethodError, match="shape"):
        a.act(np.zeros((2, 100, 100), np.float32))


def test_a_policy_file_flies_only_as_the_method_it_records(tmp_path):
    """dt-td3-ego and td3-ego fly the same observation shapes: only the record tells them
    apart, so another method's file must be refused, not flown under the wrong name."""
    from skytwin.agents.policies import load_policy
    from skytwin.agents.td3 import TD3Agent
    from skytwin.env.factory import make_env

    env = make_env(get_method("dt-td3-ego"), Config())
    agent = TD3Agent(env.observation_space, env.action_space, preset="mlp", seed=3)
    path = save_policy(agent, tmp_path / "p.pt", {"method": "dt-td3-ego"})
    assert load_policy(get_method("dt-td3-ego"), Config(), path).obs_shape
    with pytest.raises(MethodError) as err:
        load_policy(get_method("td3-ego"), Config(), path)
    assert str(err.value) == (
        f"policy file {str(path)!r} records method 'dt-td3-ego', not 'td3-ego': fly it with "
        "--method dt-td3-ego, or give a policy file of 'td3-ego'"
    )
    with pytest.raises(MethodError, match="records method 'dt-td3-ego'"):
        evaluate("td3-ego", Config(), range(1), path, workers=1)


def test_an_evaluation_records_its_paths_relative_to_the_repository(
    tmp_path, tiny_policy, monkeypatch
):
    from skytwin.methods import MODELS_DIR
    from skytwin.paths import portable, source_root

    root = source_root()
    assert portable(MODELS_DIR / "dt-td3.pt") == "models/dt-td3.pt"
    assert portable(root / "scenes" / ".." / "scenes" / "helsinki.json") == "scenes/helsinki.json"
    assert portable(tiny_policy) == str(tiny_policy)  # outside the checkout: as given
    monkeypatch.chdir(root / "models")
    assert portable("../models/dt-td3.pt") == "models/dt-td3.pt"  # from the current folder
    monkeypatch.chdir(tmp_path)
    assert portable("x.pt") == "x.pt"
    small = scenario_config(Config().override({"slot.max_slots": 5}), users=3, buildings=4)
    assert evaluate("dt-td3-ego-mix", small, range(1), workers=1)["policy"] == (
        "models/dt-td3-ego-mix.pt"
    )
    flown = evaluate("dt-td3-ego", small, range(1), tiny_policy, workers=1)
    assert flown["policy"] == str(tiny_policy)
