"""LawnEnv: hand-computed reward cases, twin vs snapshot, episode end, API and errors."""

import importlib
import math

import gymnasium as gym
import numpy as np
import pytest
from scripted_policies import ClimbAndGo, displacement_to_action

import skytwin
from skytwin.config import Config
from skytwin.env.lawn import METRIC_NAMES, LawnEnv
from skytwin.world.scene import Scene

CFG = Config()
RC = CFG.reward
STEP_M = CFG.uav.v_max_mps * CFG.slot.slot_s  # 48 m at full speed
FAR_GU = [[900.0, 10.0, 0.0]]


def _scene(users, boxes=()):
    lo = np.array([b[0] for b in boxes], dtype=float).reshape(-1, 3)
    hi = np.array([b[1] for b in boxes], dtype=float).reshape(-1, 3)
    return Scene(box_min_m=lo, box_max_m=hi, users_m=np.array(users, dtype=float))


def _env(shield, scene, **kw):
    env = LawnEnv(shield=shield, users=scene.n_users, **kw)
    obs, info = env.reset(seed=0, options={"scene": scene})
    return env, obs, info


def _fly(env, delta_m):
    return env.step(displacement_to_action(np.asarray(delta_m, dtype=float), env.cfg))


BUILDING = ([40.0, 0.0, 0.0], [90.0, 50.0, 100.0])  # east of the start, 100 m tall


def test_a_move_closing_more_than_jdr_gives_w51_delta():
    env, _, _ = _env("twin", _scene(FAR_GU))
    _, _, _, _, info = _fly(env, [STEP_M, 0.0, 0.0])
    d0 = math.hypot(900.0 - 10.0, 20.0)
    d1 = math.hypot(900.0 - 10.0 - STEP_M, 20.0)
    assert d0 - d1 > RC.j_dr_m
    assert info["reward_terms"]["r5"] == pytest.approx(RC.w51 * (d0 - d1), rel=1e-6)
    assert info["target_user"] == 0 and not info["averted"] and not info["crash"]


def test_a_move_into_a_known_building_is_averted_in_twin_mode():
    env, _, _ = _env("twin", _scene(FAR_GU, [BUILDING]))
    _fly(env, [0.0, 0.0, STEP_M])  # climb to 68 m: the sensing disk (39 m) reaches x = 45
    assert env.sim.known_height_m[4, 0] == 100.0
    before = env.sim.position_m.copy()
    _, reward, _, _, info = _fly(env, [STEP_M, 0.0, 0.0])
    assert info["averted"] and not info["crash"]
    assert info["reward_terms"]["r1"] == -RC.w1
    np.testing.assert_array_equal(env.sim.position_m, before)
    assert reward == pytest.approx(info["reward_terms"]["total"])


def test_the_completing_slot_adds_w7_minus_tf_and_the_served_gu_vanishes():
    env, obs, _ = _env("twin", _scene([[305.0, 305.0, 0.0]]), data_mbit=5.0)
    assert obs[0][30, 30] == pytest.approx(-1.0)  # K = 1: mu = 1, scaled -mu J_dp / (K J_dp)
    policy, t = ClimbAndGo(), 0
    while True:
        t += 1
        obs, reward, terminated, truncated, info = env.step(policy(env))
        if terminated or truncated:
            break
        assert info["reward_terms"]["r7"] == 0.0
    terms = info["reward_terms"]
    assert terminated and not truncated and t > 1
    assert terms["r7"] == pytest.approx(RC.w7 - t)
    assert reward == pytest.approx(terms["shaped"] + RC.w7 - t)
    assert info["completed"] and info["mission_time_s"] == pytest.approx(t * CFG.slot.slot_s)
    assert obs[0].min() == 0.0  # no APF left, only the communication disk


def _reveal_then_leave(shield):
    env, obs, _ = _env(shield, _scene(FAR_GU, [BUILDING]))
    obs, *_ = _fly(env, [0.0, 0.0, STEP_M])
    seen = obs[1][4, 0]
    for _ in range(4):  # fly north, far out of the 39 m sensing disk
        obs, *_, info = _fly(env, [0.0, STEP_M, 0.0])
        assert not info["averted"]
    return seen, obs[1][4, 0]


def test_twin_keeps_a_revealed_building_and_snapshot_forgets_it():
    seen_twin, later_twin = _reveal_then_leave("twin")
    seen_snap, later_snap = _reveal_then_leave("snapshot")
    assert seen_twin == seen_snap == pytest.approx(100.0 / 150.0)
    assert later_twin == pytest.approx(100.0 / 150.0)
    assert later_snap == 0.0


def _rollout(seed, n_steps=80):
    env = LawnEnv(shield="twin")
    rng = np.random.default_rng(123)
    out = [env.reset(seed=seed)]
    for _ in range(n_steps):
        out.append(env.step(rng.uniform(-1, 1, 3).astype(np.float32)))
    return out


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return np.array_equal(a, b, equal_nan=isinstance(a, (float, np.ndarray)))


def test_same_seed_and_actions_give_identical_trajectories():
    a, b = _rollout(7), _rollout(7)
    assert _same(a, b)
    assert not _same(a, _rollout(8))


def test_reset_draws_a_fresh_scene_each_episode():
    env = LawnEnv()
    env.reset(seed=3)
    first = env.sim.scene.users_m.copy()
    env.reset()
    assert not np.array_equal(first, env.sim.scene.users_m)


def test_truncation_at_max_slots_carries_the_episode_metrics():
    cfg = CFG.override({"slot.max_slots": 4})
    env = LawnEnv(config=cfg)
    env.reset(seed=1)
    for t in range(1, 5):
        _, _, terminated, truncated, info = env.step(np.array([-1.0, 0.0, 0.0]))
        assert not terminated and truncated == (t == 4)
    assert set(METRIC_NAMES) <= set(info) and info["episode_metrics"]["slots"] == 4
    assert math.isnan(info["mission_time_s"]) and info["completed"] is False
    assert all(isinstance(info[k], (int, float)) for k in METRIC_NAMES)


def test_registered_env_and_its_time_limit_truncate_together():
    cfg = CFG.override({"slot.max_slots": 3})
    env = gym.make("skytwin/Lawn-v0", shield="strict", config=cfg, max_episode_steps=3)
    env.reset(seed=0)
    infos = [env.step(np.array([-1.0, 0.0, 0.0])) for _ in range(3)]
    assert [step[3] for step in infos] == [False, False, True]
    assert infos[-1][4]["slots"] == 3
    assert gym.spec("skytwin/Lawn-v0").max_episode_steps == 500 == CFG.slot.max_slots


def test_registration_survives_a_reimport():
    importlib.reload(skytwin)
    assert "skytwin/Lawn-v0" in gym.registry


def test_every_step_info_has_the_documented_keys():
    env = LawnEnv()
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert {"reward_terms", "served", "averted", "crash", "target_user"} <= set(info)
    assert set(info["reward_terms"]) == {
        "r1",
        "r2",
        "r3",
        "r4",
        "r5",
        "r6",
        "r7",
        "shaped",
        "total",
    }


def test_keyword_arguments_override_the_scenario():
    env = LawnEnv(users=3, buildings=2, data_mbit=2.0, scheduler="greedy")
    env.reset(seed=0)
    assert env.sim.scene.n_users == 3 and env.sim.scene.n_buildings == 2
    assert env.cfg.mission.data_mbit == 2.0 and env.cfg.scheduler.method == "greedy"
    assert LawnEnv(obstacle_ratio=0.02).cfg.city.obstacle_ratio == 0.02


def test_a_given_scene_and_schedule_are_used():
    scene = _scene([[100.0, 500.0, 0.0], [500.0, 100.0, 0.0], [700.0, 700.0, 0.0]])
    env = LawnEnv(users=3)
    env.reset(seed=0, options={"scene": scene, "schedule": [2, 0, 1]})
    assert env.sim.scene is scene and env.sim.schedule.tolist() == [2, 0, 1]
    assert env.sim.target_user() == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"shield": "twins"}, "twins"),
        ({"buildings": 3, "obstacle_ratio": 0.01}, "not both"),
        ({"render_mode": "human"}, "human"),
        ({"scheduler": "annealing"}, "annealing"),
    ],
)
def test_bad_arguments_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LawnEnv(**kwargs)


def test_nan_action_and_bad_options_raise():
    env = LawnEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="scenery"):
        env.reset(options={"scenery": None})


def test_state_disks_are_the_simulators_footprints():
    from skytwin.twin.footprint import disk_mask

    env = LawnEnv(shield="snapshot")
    env.reset(seed=2)
    rng = np.random.default_rng(4)
    for _ in range(30):
        obs, *_ = env.step(rng.uniform(-1, 1, 3))
        sim, pos = env.sim, env.sim.position_m
        free = sim.state_height_m() <= 0.0
        sen = disk_mask(pos, pos[2] * math.tan(CFG.radio.beta_sen_rad), CFG.area)
        com = disk_mask(pos, pos[2] * math.tan(CFG.radio.beta_com_rad), CFG.area)
        np.testing.assert_array_equal((obs[1] > 0) & free, sen & free)
        np.testing.assert_array_equal(sen, sim.snapshot)  # S2's disk is the latest sensing
        expected_s1 = np.clip(env._builder._base + pos[2] / CFG.uav.z_max_m * com, -1, 1)
        np.testing.assert_allclose(obs[0], expected_s1, atol=1e-6)


def test_a_scene_with_another_user_count_is_refused():
    with pytest.raises(ValueError, match="users=1"):
        LawnEnv(users=3).reset(seed=0, options={"scene": _scene(FAR_GU)})
