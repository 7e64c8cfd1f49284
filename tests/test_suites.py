"""Suites, seed blocks, the crash rule, the progress reward, ego-link and planner-free."""

import dataclasses
import math
from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest

import skytwin.env  # noqa: F401  (registers skytwin/Lawn-v0)
from skytwin.config import Config, ConfigError
from skytwin.env.factory import make_env
from skytwin.env.progress_reward import (
    APPROACH_WEIGHT,
    BLOCKED_COST,
    CRASH_COST,
    TIME_COST,
    progress_reward,
)
from skytwin.evaluate import heldout_seed
from skytwin.methods import get_method
from skytwin.seeds import BLOCK_SIZE, SPLIT_SIZE, split_base
from skytwin.suites import SuiteError, load_suite, suite_config, suite_names
from skytwin.world.city import scene_from_seed


def test_paper_suite_is_the_default_config_bit_for_bit():
    assert load_suite("paper").config == Config()
    assert suite_config(None) == Config()


def test_the_named_suites_exist_and_say_where_their_numbers_come_from():
    assert {"paper", "heavy", "regulated", "regulated-heavy", "helsinki-heavy"} <= set(
        suite_names()
    )
    for name in suite_names():
        suite = load_suite(name)
        assert suite.description and suite.sources


def test_hard_suite_values():
    cfg = load_suite("regulated-heavy").config
    assert (cfg.uav.z_max_m, cfg.city.obstacle_ratio, cfg.mission.data_mbit) == (120.0, 0.10, 50.0)
    assert cfg.uav.on_crash == "end"
    assert load_suite("helsinki-heavy").scene == "helsinki-heavy"


def test_unknown_suite_suggests_the_closest():
    with pytest.raises(SuiteError, match="did you mean 'regulated-heavy'"):
        load_suite("regulated-hevy")


def test_set_applies_on_top_of_a_suite():
    cfg = suite_config("heavy", {"mission.n_users": 5})
    assert (cfg.mission.n_users, cfg.mission.data_mbit) == (5, 50.0)


def test_every_suite_has_its_own_seed_block():
    blocks = [load_suite(n).config.mission.seed_block for n in suite_names()]
    assert len(set(blocks)) == len(blocks) and load_suite("paper").config.mission.seed_block == 0


def test_seed_blocks_are_disjoint_and_block_0_is_today():
    assert split_base("evaluation") == SPLIT_SIZE and split_base("validation") == 3 * SPLIT_SIZE
    bases = {
        (s, b): split_base(s, b) for s in ("evaluation", "mission", "validation") for b in range(4)
    }
    starts = sorted(bases.values())
    assert all(b - a >= SPLIT_SIZE for a, b in zip(starts, starts[1:], strict=False))
    assert split_base("evaluation", 1) == split_base("evaluation") + BLOCK_SIZE
    assert heldout_seed(Config(), 7) == 10**6 + 7


def test_on_crash_end_terminates_and_stay_goes_on():
    with pytest.raises(ConfigError, match="on_crash"):
        Config().override({"uav.on_crash": "explode"})
    scene = scene_from_seed(Config(), 10**6)
    target = scene.box_min_m[0] + (scene.box_max_m[0] - scene.box_min_m[0]) / 2
    for rule, expect_end in (("end", True), ("stay", False)):
        cfg = Config().override({"uav.on_crash": rule})
        env = gymnasium.make("skytwin/Lawn-v0", shield="snapshot", config=cfg).unwrapped
        env.reset(seed=0, options={"scene": scene})
        env.sim._pos = (float(target[0]) - 30.0, float(target[1]), 30.0)  # beside the wall
        crashed = ended = False
        for _ in range(5):
            _, _, term, _, info = env.step(np.array([0.0, 0.0, -1.0], dtype=np.float32))
            crashed |= info["crash"]
            if info["crash"]:
                ended = term
                break
        assert crashed and ended is expect_end


def _outcome(**kw):
    base = dict(
        target_dist_before_m=100.0,
        target_dist_after_m=52.0,
        bits=0.0,
        served_user=-1,
        averted=False,
        crash=False,
    )
    return SimpleNamespace(**(base | kw))


def test_progress_reward_closed_form():
    step = 48.0
    r = progress_reward(_outcome(), 0.0, 50e6, step)
    assert math.isclose(r, APPROACH_WEIGHT * 48.0 / step - TIME_COST)
    r = progress_reward(_outcome(bits=20e6, served_user=3), 10e6, 50e6, step)
    assert math.isclose(r, 10e6 / 50e6 + APPROACH_WEIGHT - TIME_COST)  # capped at the need
    blocked = progress_reward(_outcome(averted=True, target_dist_after_m=100.0), 0.0, 50e6, step)
    assert math.isclose(blocked, -TIME_COST - BLOCKED_COST)
    crash = progress_reward(_outcome(crash=True, target_dist_after_m=100.0), 0.0, 50e6, step)
    assert math.isclose(crash, -TIME_COST - CRASH_COST)
    no_target = progress_reward(_outcome(target_dist_before_m=math.nan), 0.0, 50e6, step)
    assert math.isclose(no_target, -TIME_COST)


def test_a_mission_sums_its_data_to_k_under_the_progress_reward():
    cfg = suite_config("heavy", {"uav.on_crash": "stay"})
    env = make_env(get_method("scripted-ego-link"), cfg)
    obs, _ = env.reset(seed=3, options={"scene": scene_from_seed(cfg, 10**6 + 3)})
    from skytwin.env.progress_reward import useful_bits

    data = 0.0
    for _ in range(500):
        obs, _, term, trunc, info = env.step(np.array([1.0, -1.0, 0.0], dtype=np.float32))
        data += useful_bits(env.unwrapped.sim, env.unwrapped.last_outcome) / 50e6
        if term or trunc:
            break
    assert info["completed"] and math.isclose(data, cfg.mission.n_users)


def test_ego_link_state_adds_three_entries_in_bounds():
    from skytwin.env.ego_state import ego_dim

    cfg = suite_config("regulated-heavy")
    env = make_env(get_method("dt-td3-ego-link"), cfg)
    obs, _ = env.reset(seed=0, options={"scene": scene_from_seed(cfg, heldout_seed(cfg, 0))})
    assert obs.shape == (ego_dim(link=True),) == (ego_dim() + 3,)
    assert obs[-3:].tolist() == [1.0, -1.0, -1.0]  # all data left, nobody served yet
    served_rates = []
    for _ in range(60):
        obs, *_ = env.step(np.array([1.0, -1.0, 0.0], dtype=np.float32))
        assert np.all(np.abs(obs) <= 1.0)
        served_rates.append(obs[-2])
    assert max(served_rates) > -1.0  # some slot served a GU and reported its rate


def test_ego_near_state_appends_the_target_offset_at_100_m_full_scale():
    from skytwin.env.ego_state import NEAR_SCALE_M, ego_dim

    cfg = suite_config("regulated-heavy")
    scene = scene_from_seed(cfg, heldout_seed(cfg, 0))
    near, link = (make_env(get_method(m), cfg) for m in ("dt-td3-ego-near", "dt-td3-ego-link"))
    a, _ = near.reset(seed=0, options={"scene": scene})
    b, _ = link.reset(seed=0, options={"scene": scene})
    act = np.array([1.0, -1.0, 0.0], dtype=np.float32)
    close = 0
    for _ in range(40):
        sim = near.unwrapped.sim
        assert a.shape == (ego_dim(link=True, near=True),) == (ego_dim(link=True) + 2,)
        np.testing.assert_array_equal(a[:-2], b)  # the ego-link state, then two entries
        k = sim.target_user()
        want = np.clip((sim.scene.users_m[k][:2] - sim.position_m[:2]) / NEAR_SCALE_M, -1, 1)
        np.testing.assert_allclose(a[-2:], want, atol=1e-6)
        close += bool(np.all(np.abs(a[-2:]) < 1.0))
        a, b = near.step(act)[0], link.step(act)[0]
    assert close > 0  # some slot came within the near field's full scale


@pytest.mark.parametrize("shield", ["twin", "snapshot"])
def test_ego_seen_state_reads_every_unseen_cell_of_the_local_map_as_a_wall(shield):
    from skytwin.env.ego_state import HALF_WINDOW_CELLS, N_SCALARS

    cfg = suite_config("regulated-heavy")
    scene = scene_from_seed(cfg, heldout_seed(cfg, 0))
    near_m = dataclasses.replace(get_method("dt-td3-ego-near"), shield=shield)
    near, seen = make_env(near_m, cfg), make_env(dataclasses.replace(near_m, state="ego-seen"), cfg)
    a, _ = near.reset(seed=0, options={"scene": scene})
    b, _ = seen.reset(seed=0, options={"scene": scene})
    w, size = HALF_WINDOW_CELLS, 2 * HALF_WINDOW_CELLS + 1
    walls = []
    for _ in range(30):
        sim = seen.unwrapped.sim
        mask = sim.snapshot if shield == "snapshot" else sim.known
        ix, iy = (sim.position_m[:2] // [cfg.area.cell_x_m, cfg.area.cell_y_m]).astype(int)
        win_a = a[N_SCALARS : N_SCALARS + size * size].reshape(size, size)
        win_b = b[N_SCALARS : N_SCALARS + size * size].reshape(size, size)
        for di in range(size):  # brute force, cell by cell
            for dj in range(size):
                i, j = ix + di - w, iy + dj - w
                inside = 0 <= i < mask.shape[0] and 0 <= j < mask.shape[1]
                want = win_a[di, dj] if inside and mask[i, j] else 1.0
                assert win_b[di, dj] == want
        window = range(N_SCALARS, N_SCALARS + size * size)
        np.testing.assert_array_equal(np.delete(a, window), np.delete(b, window))
        walls.append(int((win_b == 1.0).sum() - (win_a == 1.0).sum()))
        act = np.array([1.0, -0.5, 0.0], dtype=np.float32)  # 45 degrees up, at the target
        a, b = near.step(act)[0], seen.step(act)[0]
    assert max(walls) > 0  # some unseen cell was free in the known heights


def test_ego_link_methods_are_one_family_with_a_yardstick():
    from skytwin.methods import paired, yardstick

    assert yardstick(get_method("dt-td3-ego-link")).name == "scripted-ego-link"
    assert ("dt-td3-ego-link", "td3-ego-link") in paired("shield", "twin", "snapshot")
    assert dataclasses.replace(get_method("dt-td3"), reward="progress").faithful is False


def test_planner_free_completes_a_hard_city_without_crashing():
    from skytwin.evaluate import evaluate

    cfg = suite_config("regulated-heavy")
    for name in ("planner-free", "planner-free-strict"):
        agg = evaluate(name, cfg, [0], workers=1, lower_bound=False)["aggregate"]
        assert agg["crash_free_rate"] == 1.0 and agg["completion_rate"] == 1.0


def test_horizon_altitude_keeps_a_slot_inside_the_sensed_disk():
    from skytwin.planning.freespace import horizon_altitude_m

    cfg = Config()
    z = horizon_altitude_m(cfg)
    reach = z * math.tan(cfg.radio.beta_sen_rad)
    assert reach >= cfg.uav.v_max_mps * cfg.slot.slot_s + cfg.uav.clearance_m
    assert 100.0 < z < 120.0


def test_room_figure_flies_the_oracle_beside_each_method(tmp_path):
    from skytwin.experiments.common import Budget, read_csv
    from skytwin.experiments.registry import make_figure

    cfg = suite_config("regulated", {"mission.n_users": 3})
    budget = Budget(scenarios=1, points=1, methods=("scripted-ego-link",), workers=1)
    made = make_figure("room", cfg, out=tmp_path, budget=budget)
    rows = read_csv(tmp_path / "fig_room.csv")
    assert made["png"].exists() and [r["method"] for r in rows] == ["scripted-ego-link"]
    assert float(rows[0]["data_mbit"]) == 50.0 and float(rows[0]["missions"]) == 1
    if float(rows[0]["both_completed"]):
        assert float(rows[0]["time_over_oracle_mean"]) >= 0.5


def test_card_reads_the_committed_paper_evaluations(tmp_path):
    from skytwin.experiments.registry import make_figure

    made = make_figure("card", Config(), out=tmp_path)
    rows = {r["method"]: r for r in made["results"]}
    assert made["png"].exists() and "planner-oracle" not in rows
    narrow = rows["scripted-map-narrow"]
    assert narrow["completion"] == 1.0 and narrow["runs"] == 1
    assert narrow["completion_ci"][0] < 1.0 <= narrow["completion_ci"][1] + 1e-12
    assert 1.0 <= narrow["time_over_oracle"] < 1.2  # the README's 1.06 x
    assert rows["dt-td3"]["completion"] == 0.0 and rows["dt-td3"]["score_iqm"] == 0.0


def test_the_runs_figure_reads_the_committed_runs_of_each_suite(tmp_path):
    from skytwin.experiments.registry import make_figure

    for suite, dt, no_dt in (("paper", "dt-td3-map-narrow", "td3-map-narrow"),
                             ("regulated-heavy", "dt-td3-ego-res", "td3-ego-res")):  # fmt: skip
        made = make_figure("runs", suite_config(suite), out=tmp_path / suite)
        rows = made["results"]
        methods = {r["name"]: r for r in rows if r["kind"] == "method"}
        pairs = {(r["a"], r["b"]): r for r in rows if r["kind"] == "pair"}
        assert made["png"].exists() and "planner-oracle" not in methods
        m, p, eps = methods[dt], pairs[(dt, no_dt)], 1e-9  # eps: equal runs round
        assert m["runs"] >= 2 and m["low"] - eps <= m["value"] <= m["high"] + eps <= 1.0 + 2 * eps
        assert 0.0 <= p["low"] - eps <= p["value"] <= p["high"] + eps <= 1.0 + 2 * eps
        kinds = [r["kind"] for r in rows]
        assert kinds == sorted(kinds, key=("method", "pair").index)  # the methods, then the pairs


def test_a_suite_on_a_scene_flies_the_suite_s_data_volume():
    from skytwin.scenes.file import load_scene_file

    for name in suite_names():
        suite = load_suite(name)
        if suite.scene:
            scene_file = load_scene_file(suite.scene)
            assert scene_file.data_mbit == suite.config.mission.data_mbit
            assert scene_file.config(suite.config).mission.data_mbit == 50.0


def test_the_glide_rule_climbs_far_out_and_comes_down_to_its_point_near_the_target():
    import math

    from skytwin.planning.glide import GlideRule, glide_action

    cfg, rule = suite_config("regulated-heavy"), GlideRule()
    user = np.array([500.0, 500.0, 0.0])
    np.testing.assert_allclose(glide_action(rule, np.array([100.0, 500.0, 120.0]), user, cfg),
                               [1.0, 0.0, 0.0])  # at the ceiling: level, full speed  # fmt: skip
    np.testing.assert_allclose(glide_action(rule, np.array([100.0, 500.0, 50.0]), user, cfg),
                               [1.0, -0.5, 0.0])  # below it: 45 degrees up  # fmt: skip
    pos = np.array([480.0, 500.0, 90.0])  # 20 m out, 30 m above the glide's end point
    a = glide_action(rule, pos, user, cfg)
    step = cfg.uav.v_max_mps * cfg.slot.slot_s
    assert math.isclose(a[0], 2 * math.hypot(20.0, 30.0) / step - 1)  # there in this slot
    assert math.isclose((a[1] + 1) * math.pi / 2, math.atan2(20.0, -30.0))  # straight at it
    hover = glide_action(rule, np.array([500.0, 500.0, 60.0]), user, cfg)
    assert hover[0] == -1.0  # at the point: speed 0


def _fake_sim(cfg, pos_m, user_m, known, height_m):
    """A simulator stand-in for the glide-safe rule: its position, one target, the twin."""
    return SimpleNamespace(
        cfg=cfg, position_m=np.asarray(pos_m, float), target_user=lambda: 0,
        scene=SimpleNamespace(users_m=np.asarray([user_m], float)),
        known=known, known_height_m=height_m, snapshot=known.copy(), snapshot_source_m=height_m,
    )  # fmt: skip


def test_the_safe_glide_climbs_straight_up_where_the_twin_is_blind_and_glides_where_it_sees():
    from skytwin.planning.glide import SafeGlidePolicy

    cfg = suite_config("regulated-heavy")
    shape = (cfg.area.grid_m, cfg.area.grid_n)
    step_m = cfg.uav.v_max_mps * cfg.slot.slot_s
    policy = SafeGlidePolicy()
    for z_m in (50.0, 100.0):  # room for a full step, and only 20 m to the ceiling
        sim = _fake_sim(cfg, [100.0, 500.0, z_m], [500.0, 500.0, 0.0],
                        np.zeros(shape, bool), np.zeros(shape))  # fmt: skip
        env = SimpleNamespace(unwrapped=SimpleNamespace(sim=sim))
        policy.reset(env)
        blind = policy.act(None, env)
        assert blind[1] == -1.0  # straight up
        climb_m = (blind[0] + 1.0) / 2.0 * step_m
        assert math.isclose(climb_m, min(step_m, cfg.uav.z_max_m - z_m), rel_tol=1e-6)
        sim.known[:] = True  # every cell seen, none a building: the glide's own 45 degrees
        sim.snapshot[:] = True
        np.testing.assert_allclose(policy.act(None, env), [1.0, -0.5, 0.0])


def test_the_safe_glide_heads_around_a_known_building_above_the_ceiling():
    from skytwin.planning.glide import DETOUR_MARGIN_M, SafeGlidePolicy, detour_point_m

    cfg = suite_config("regulated-heavy")
    shape = (cfg.area.grid_m, cfg.area.grid_n)
    height = np.zeros(shape)
    height[30:32, 40:60] = 150.0  # a wall x 300..320 m, y 400..600 m, above the 120 m ceiling
    pos, user = [100.0, 500.0, 120.0], [500.0, 500.0, 0.0]
    sim = _fake_sim(cfg, pos, user, np.ones(shape, bool), height)
    aim = detour_point_m(sim, np.array(user), cfg)
    grow = cfg.uav.clearance_m + DETOUR_MARGIN_M
    assert abs(aim[1] - 500.0) >= 100.0 + grow - 1e-6  # past an end of the wall
    assert abs(aim[0] - 300.0) <= grow + 1.0  # at its near corner
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    xy = np.array(pos[:2]) + t * (aim[:2] - np.array(pos[:2]))  # brute force along the leg
    gap = np.maximum(np.maximum(300.0 - xy[:, 0], xy[:, 0] - 320.0),
                     np.maximum(400.0 - xy[:, 1], xy[:, 1] - 600.0))  # fmt: skip
    assert gap.min() >= cfg.uav.clearance_m
    env = SimpleNamespace(unwrapped=SimpleNamespace(sim=sim))
    policy = SafeGlidePolicy()
    policy.reset(env)
    turn_rad = policy.act(None, env)[2] * math.pi
    want_rad = math.atan2(aim[1] - 500.0, aim[0] - 100.0)  # the target's bearing is 0
    assert math.isclose(turn_rad, want_rad, abs_tol=1e-9)
    height[30:32, 40:60] = 100.0  # below the ceiling: overflown, no detour
    np.testing.assert_array_equal(detour_point_m(sim, np.array(user), cfg), user)


@pytest.mark.parametrize("name", ["itu-suburban", "itu-urban", "itu-high-rise"])
def test_an_itu_suite_reaches_its_p1410_preset(name):
    """alpha within 0.02, beta exactly, gamma within 5 % over 4 held-out cities (issue 40)."""
    from skytwin.suites.difficulty import built_up

    suite = load_suite(name)
    got = built_up(suite.config, 4)
    assert got["alpha"] == pytest.approx(suite.itu["alpha"], abs=0.02)
    assert got["beta_per_km2"] == suite.itu["beta_per_km2"]
    assert got["gamma_m"] == pytest.approx(suite.itu["gamma_m"], rel=0.05)


def test_built_up_statistics_of_a_hand_made_city(monkeypatch):
    """Two 10 x 20 m buildings of 3 m and 4 m on 1 km^2: alpha 4e-4, beta 2, gamma 2.5 m."""
    from skytwin.suites import difficulty
    from skytwin.world.scene import Scene

    scene = Scene(
        box_min_m=np.array([[100.0, 100.0, 0.0], [300.0, 300.0, 0.0]]),
        box_max_m=np.array([[110.0, 120.0, 3.0], [310.0, 320.0, 4.0]]),
        users_m=np.array([[500.0, 500.0, 0.0]]),
    )
    monkeypatch.setattr(difficulty, "suite_scenes", lambda cfg, n, name=None: [(cfg, scene, 0)])
    got = difficulty.built_up(Config(), 1)
    assert got["alpha"] == pytest.approx(400 / 1e6)
    assert got["beta_per_km2"] == 2.0
    assert got["gamma_m"] == pytest.approx(((9 + 16) / 4) ** 0.5)


def test_the_energy_reward_charges_each_kilojoule_of_the_slot():
    """progress-energy = progress-time - 0.2 per kJ (issue 37): a hovering slot of 0.2 kJ
    pays 0.04 more; the other rewards ignore the energy."""
    from skytwin.env.progress_reward import ENERGY_COST_PER_KJ, WEIGHTS

    hover = _outcome(energy_j=202.2, target_dist_before_m=math.nan)
    timed = progress_reward(hover, 0.0, 50e6, 48.0, WEIGHTS["progress-time"])
    frugal = progress_reward(hover, 0.0, 50e6, 48.0, WEIGHTS["progress-energy"])
    assert math.isclose(timed - frugal, ENERGY_COST_PER_KJ * 0.2022)
    assert math.isclose(timed, -0.2)
    assert progress_reward(hover, 0.0, 50e6, 48.0) == -TIME_COST


def test_the_energy_method_flies_its_reward_and_the_batched_env_refuses_it():
    from skytwin.env.vector import LawnVectorEnv

    env = make_env(get_method("dt-td3-ego-res-energy"), suite_config("endurance"))
    env.reset(seed=0)
    _, reward, *_ = env.step(np.zeros(3, dtype=np.float32))
    assert math.isfinite(reward)
    with pytest.raises(ValueError, match="reward = 'progress-energy' is not batched"):
        LawnVectorEnv(2, reward="progress-energy")
