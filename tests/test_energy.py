"""Propulsion energy (skytwin.energy) and the battery, against closed forms.

Zeng, Xu, Zhang (IEEE TWC 2019) eq. (12) with its Table I parameters gives P0 = 79.86 W,
Pi = 88.63 W, hover 168.5 W, the least power 126.0 W at 10.2 m/s and the least energy
per metre at 18.3 m/s; each is recomputed here from the parameters, and the missions'
energy is checked against the slot model: additive, hover power x time, climb work.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

import skytwin  # noqa: F401  (registers skytwin/Lawn-v0)
from skytwin.config import Config, ConfigError, EnergyConfig
from skytwin.energy import (
    Propulsion,
    hover_power_w,
    level_power_w,
    min_energy_speed_mps,
    min_power_speed_mps,
    slot_energy_j,
    trail_energy_j,
    usable_battery_j,
)
from skytwin.env.lawn import LawnEnv
from skytwin.evaluate import aggregate
from skytwin.simulator import Simulator
from skytwin.world.city import scene_from_seed

E = EnergyConfig()
HOVER = np.array([-1.0, 0.0, 0.0])
"""Speed action -1: v = 0, the UAV hovers where it is."""


def test_blade_induced_and_hover_power_from_the_parameters():
    rho, s, a = E.air_density_kgpm3, E.rotor_solidity, E.rotor_disc_area_m2
    p0 = (
        E.profile_drag_coefficient
        / 8
        * rho
        * s
        * a
        * E.blade_angular_velocity_radps**3
        * (E.rotor_radius_m**3)
    )
    pi = (1 + E.induced_power_correction) * E.weight_n**1.5 / math.sqrt(2 * rho * a)
    model = Propulsion.of(E)
    assert model.blade_w == pytest.approx(p0, rel=1e-12) == pytest.approx(79.86, abs=0.005)
    assert model.induced_w == pytest.approx(pi, rel=1e-12) == pytest.approx(88.63, abs=0.005)
    assert hover_power_w(E) == pytest.approx(168.48, abs=0.01) == level_power_w(0.0, E)
    # v0 is the hover induced velocity sqrt(W / (2 rho A)) to the parameters' 3 digits
    assert E.mean_induced_velocity_mps == pytest.approx(math.sqrt(E.weight_n / (2 * rho * a)), 1e-3)


def test_level_power_is_zengs_eq_12_term_by_term():
    v = np.array([0.0, 5.0, 10.0, 18.0, 40.0])
    v0, u = E.mean_induced_velocity_mps, E.tip_speed_mps
    m = Propulsion.of(E)
    naive = (
        m.blade_w * (1 + 3 * v**2 / u**2)
        + m.induced_w * np.sqrt(np.sqrt(1 + v**4 / (4 * v0**4)) - v**2 / (2 * v0**2))
        + 0.5 * E.fuselage_drag_ratio * E.air_density_kgpm3 * E.rotor_solidity
        * E.rotor_disc_area_m2 * v**3
    )  # fmt: skip
    np.testing.assert_allclose(level_power_w(v, E), naive, rtol=1e-9)
    assert 600 < level_power_w(40.0, E) < 800  # "several hundred watts at 40 m/s"


def test_least_power_speed_and_power():
    v = min_power_speed_mps(E)
    p = level_power_w(v, E)
    assert v == pytest.approx(10.21, abs=0.01) and p == pytest.approx(126.0, abs=0.05)
    h = 1e-3  # a minimum: zero slope, and no grid speed does better
    assert abs(level_power_w(v + h, E) - level_power_w(v - h, E)) / (2 * h) < 1e-3
    assert level_power_w(np.linspace(0, 60, 6001), E).min() >= p - 1e-9


def test_least_energy_per_metre_speed_is_the_tangent_from_the_origin():
    v = min_energy_speed_mps(E)
    assert v == pytest.approx(18.30, abs=0.01)
    assert level_power_w(v, E) / v == pytest.approx(8.83, abs=0.005)  # J/m
    h = 1e-4  # P(V) / V is least where P'(V) = P(V) / V
    slope = (level_power_w(v + h, E) - level_power_w(v - h, E)) / (2 * h)
    assert slope == pytest.approx(level_power_w(v, E) / v, rel=1e-6)
    grid = np.linspace(0.5, 60, 6000)
    assert (level_power_w(grid, E) / grid).min() >= level_power_w(v, E) / v - 1e-9


def test_a_slot_costs_level_power_plus_climb_work_and_nothing_for_descent():
    m, slot_s = Propulsion.of(E), 1.2
    level = (m.level_power_w(20.0) + m.comm_w) * slot_s  # 24 m in 1.2 s: 20 m/s
    climb = slot_energy_j([0, 0, 50], [24, 0, 56], slot_s, E)
    assert climb == pytest.approx(level + E.weight_n * 6.0, rel=1e-12)  # W dz
    assert slot_energy_j([0, 0, 56], [0, 24, 50], slot_s, E) == pytest.approx(level, rel=1e-12)
    hover = slot_energy_j([3, 4, 50], [3, 4, 50], slot_s, E)
    assert hover == pytest.approx((hover_power_w(E) + E.comm_power_w) * slot_s, rel=1e-12)


def _walk(cfg, slots, seed=3):
    scene = scene_from_seed(cfg, seed)
    sim = Simulator(cfg, scene, list(range(scene.n_users)), "twin", np.random.default_rng(seed))
    actions = np.random.default_rng(seed).uniform(-1, 1, (slots, 3))
    actions[::4] = HOVER  # some hovers
    return sim, [sim.step(a) for a in actions]


def test_energy_is_additive_over_slots_and_follows_the_flown_positions():
    cfg = Config()
    sim, outcomes = _walk(cfg, 120)
    per_slot = np.array([o.energy_j for o in outcomes])
    assert sim.energy_j == pytest.approx(per_slot.sum(), rel=1e-12)
    from_trail = trail_energy_j(np.array(sim.trail_m), cfg.slot.slot_s, cfg.energy)
    np.testing.assert_allclose(per_slot, from_trail, rtol=1e-12)
    np.testing.assert_allclose([o.power_w for o in outcomes], per_slot / cfg.slot.slot_s)
    # a vetoed or crashed slot (the UAV stays) costs hover power
    still = [o for o in outcomes if o.moved_m == 0]
    assert still and all(
        o.energy_j == pytest.approx((hover_power_w(cfg.energy) + 1.01) * 1.2) for o in still
    )


@pytest.mark.parametrize("comm_w", [0.0, 1.01])
def test_a_hover_of_t_seconds_costs_hover_power_times_t(comm_w):
    cfg = Config().override({"energy.comm_power_w": comm_w})
    env = LawnEnv(config=cfg)
    env.reset(seed=0, options={"scene": scene_from_seed(cfg, 0)})
    for _ in range(25):
        env.step(HOVER)
    t_s = 25 * cfg.slot.slot_s
    want = (hover_power_w(cfg.energy) + comm_w) * t_s
    assert env.episode_metrics()["energy_j"] == pytest.approx(want, rel=1e-12)


def test_bits_per_joule_of_a_completed_mission_is_all_the_demand_over_the_energy():
    from skytwin.agents.policies import load_policy
    from skytwin.env.factory import make_env
    from skytwin.methods import get_method
    from skytwin.rollout import fly

    cfg = Config()
    method = get_method("planner-free")
    row = fly(make_env(method, cfg), load_policy(method, cfg, None), scene_from_seed(cfg, 5), 5)
    assert row["completed"] and row["energy_j"] > 0
    demand_bit = cfg.mission.n_users * cfg.mission.data_mbit * 1e6
    assert row["bits_per_j"] * row["energy_j"] == pytest.approx(demand_bit, rel=1e-12)
    # a mission at least as long as its slots at the least power, at most at 40 m/s
    t_s = row["slots"] * cfg.slot.slot_s
    assert 126.0 * t_s < row["energy_j"] < (level_power_w(40.0, cfg.energy) + 25) * t_s


def _battery(wh=1.0, reserve=0.5):
    return Config().override({"uav.battery_wh": wh, "uav.battery_reserve_fraction": reserve})


def test_a_hovering_uav_runs_out_of_energy_at_the_slot_the_usable_battery_is_spent():
    cfg = _battery()  # 1 Wh, half in reserve: 1800 J usable
    usable = usable_battery_j(cfg.uav)
    assert usable == pytest.approx(1800.0)
    slot_j = (hover_power_w(cfg.energy) + cfg.energy.comm_power_w) * cfg.slot.slot_s
    want_slots = math.floor(usable / slot_j) + 1  # the first slot past 1800 J: 9
    env = LawnEnv(config=cfg)
    env.reset(seed=0, options={"scene": scene_from_seed(cfg, 0)})
    t, terminated, truncated = 0, False, False
    while not (terminated or truncated) and t < 50:
        _, _, terminated, truncated, info = env.step(HOVER)
        t += 1
    assert (t, terminated, truncated) == (want_slots, True, False) and want_slots == 9
    assert info["out_of_energy"] and not info["completed"]
    assert info["energy_j"] == pytest.approx(want_slots * slot_j)


def test_without_a_battery_nothing_runs_out_and_the_aggregate_counts_those_that_do():
    assert usable_battery_j(Config().uav) is None
    env = LawnEnv(config=Config())
    env.reset(seed=0, options={"scene": scene_from_seed(Config(), 0)})
    for _ in range(30):
        assert not env.step(HOVER)[2]
    assert env.episode_metrics()["out_of_energy"] is False
    rows = [
        {"completed": c, "crashes": 0, "out_of_energy": o, "energy_j": e, "bits_per_j": b,
         "mission_time_s": 1.0 if c else None, "gus_served": 1, "averted_collisions": 0,
         "path_length_m": 1.0, "slots": 1, "episode_return": 0.0}
        for c, o, e, b in [(True, False, 100.0, 5.0), (False, True, 300.0, None)]
    ]  # fmt: skip
    agg = aggregate(rows)
    assert agg["out_of_energy_total"] == 1 and agg["energy_j_mean"] == 200.0
    assert agg["bits_per_j_mean"] == 5.0  # a mission with no energy figure is left out
    old = [{k: v for k, v in r.items() if k not in ("energy_j", "bits_per_j", "out_of_energy")}
           for r in rows]  # fmt: skip
    assert not {"energy_j_mean", "bits_per_j_mean", "out_of_energy_total"} & set(aggregate(old))


def test_the_batched_env_runs_out_of_energy_as_the_single_env():
    from skytwin.env.vector import LawnVectorEnv

    cfg = _battery()
    env = LawnVectorEnv(num_envs=2, config=cfg)
    env.reset(seed=0)
    t, terminated = 0, np.zeros(2, bool)
    while not terminated.any() and t < 20:
        _, _, terminated, truncated, info = env.step(np.tile(HOVER, (2, 1)))
        t += 1
    assert t == 9 and terminated.all() and not truncated.any()
    assert info["out_of_energy"].all() and not info["completed"].any()
    slot_j = (hover_power_w(cfg.energy) + cfg.energy.comm_power_w) * cfg.slot.slot_s
    np.testing.assert_allclose(info["energy_j"], 9 * slot_j, rtol=1e-12)


def test_energy_config_refuses_bad_values_naming_value_and_range():
    with pytest.raises(ConfigError, match=r"EnergyConfig.weight_n = 0 is out of range; "):
        EnergyConfig(weight_n=0)
    with pytest.raises(ConfigError, match=r"rotor_solidity = 2.0 is out of range; allowed \(0.0"):
        Config().override({"energy.rotor_solidity": 2.0})
    with pytest.raises(ConfigError, match=r"battery_reserve_fraction = 1.0 is out of range"):
        Config().override({"uav.battery_reserve_fraction": 1.0})


def test_an_older_replay_reads_with_nan_energy():
    from skytwin.replay import FLIGHT_COLUMNS, _current_columns

    old = list(FLIGHT_COLUMNS[:-2])
    flight = np.arange(2 * 3 * len(old), dtype=float).reshape(2, 3, len(old))
    now = _current_columns(flight, old)
    assert now.shape == (2, 3, len(FLIGHT_COLUMNS))
    np.testing.assert_array_equal(now[..., : len(old)], flight)
    assert np.isnan(now[..., FLIGHT_COLUMNS.index("energy_j")]).all()


def test_gym_make_env_reports_the_energy_metrics():
    env = gym.make("skytwin/Lawn-v0")
    env.reset(seed=1)
    info = env.step(HOVER)[4]
    assert "energy_j" not in info  # only in the final info
    metrics = env.unwrapped.episode_metrics()
    assert metrics["energy_j"] > 0 and metrics["out_of_energy"] is False


def test_the_evaluation_table_has_an_energy_column_only_where_data_exists(tmp_path):
    import json

    from skytwin.experiments.tables.report import evaluation_table

    agg = {"completion_rate": 1.0, "crash_free_rate": 1.0, "mission_time_s_mean": 50.0,
           "served_mean": 10.0, "averted_mean": 0.0, "crashes_total": 0,
           "path_length_m_mean": 1600.0}  # fmt: skip
    row = {"scenario": 0, "completed": True, "mission_time_s": 50.0}
    models = tmp_path / "models"
    models.mkdir()
    old = {"aggregate": agg, "scenarios": [row]}
    (tmp_path / "scripted.json").write_text(json.dumps(old))
    table = evaluation_table(tmp_path, models)
    assert "energy" not in table  # committed evaluations: the table as before
    new = {"aggregate": agg | {"energy_j_mean": 30_250.0}, "scenarios": [row]}
    (tmp_path / "planner-free.json").write_text(json.dumps(new))
    lines = evaluation_table(tmp_path, models).splitlines()
    assert "| energy [kJ] |" in lines[0] and lines[1].count("|---") == 13
    cells = {line.split(" | ")[0]: line.split(" | ")[-2] for line in lines[2:]}
    assert cells == {"| `planner-free`": "30.2", "| `scripted`": "-"}
    assert all(line.count("|") == lines[0].count("|") for line in lines)


def test_flight_csv_and_metrics_json_carry_the_energy(tmp_path):
    import csv

    from skytwin.jobs.mission import run_mission
    from skytwin.replay import load_replay
    from skytwin.viewer import slot_text

    result = run_mission("scripted", seed=0, out=tmp_path)
    metrics = result["metrics"]
    with (tmp_path / "flight.csv").open() as f:
        rows = list(csv.DictReader(f))
    energy = np.array([float(r["energy_j"]) for r in rows])
    power = np.array([float(r["power_w"]) for r in rows])
    assert len(rows) == metrics["slots"] and metrics["energy_j"] > 0
    assert energy.sum() == pytest.approx(metrics["energy_j"], abs=1e-3 * len(rows))
    np.testing.assert_allclose(power * Config().slot.slot_s, energy, atol=5e-3)
    assert "energy" in result["summary"]
    replay = load_replay(tmp_path / "replay.npz")
    spent_kj = energy[:10].sum() / 1e3
    assert f"energy so far {spent_kj:.1f} kJ" in slot_text(replay, 0, 10)


def test_endurance_is_regulated_heavy_with_a_battery_that_ends_the_long_missions():
    from skytwin.agents.policies import load_policy
    from skytwin.env.factory import make_env
    from skytwin.methods import get_method
    from skytwin.rollout import fly
    from skytwin.seeds import split_base
    from skytwin.suites import suite_config

    cfg = suite_config("endurance")
    hard = suite_config("regulated-heavy")
    same = {"uav.battery_wh": 28.8, "uav.battery_reserve_fraction": 0.2}
    assert cfg == hard.override(same | {"mission.seed_block": cfg.mission.seed_block})
    usable = usable_battery_j(cfg.uav)
    assert usable == pytest.approx(0.8 * 28.8 * 3600)
    method = get_method("scripted-map-narrow")  # the fixed rule
    free_cfg = cfg.override({"uav.battery_wh": None})
    with_battery, without = (make_env(method, c) for c in (cfg, free_cfg))
    policy = load_policy(method, cfg, None)
    e = cfg.energy  # the most one slot can cost: 40 m/s level or straight up
    max_slot_j = (max(level_power_w(40.0, e), hover_power_w(e) + e.weight_n * 40.0)
                  + e.comm_power_w) * cfg.slot.slot_s  # fmt: skip
    ends = []
    for j in range(8):
        seed = split_base("validation", cfg.mission.seed_block) + j
        scene = scene_from_seed(cfg, seed)
        a, b = fly(with_battery, policy, scene, seed), fly(without, policy, scene, seed)
        if b["completed"] and b["energy_j"] <= usable:  # the battery sufficed: the same flight
            assert a == b
            ends.append("completed")
        elif a["out_of_energy"]:  # ended at the first slot past the usable energy
            assert not a["completed"] and a["slots"] < b["slots"]
            assert a["energy_j"] > usable >= a["energy_j"] - max_slot_j
            ends.append("out of energy")
    assert {"completed", "out of energy"} <= set(ends)  # both outcomes occur
