"""The batched env (skytwin.env.vector) flies the single envs' transitions, N at a time.

For each covered state, shield and wrapper axis, N single envs (``factory.make_env``,
stepped by Gymnasium's ``SyncVectorEnv`` in its next-step autoreset mode) and the
batched env (``factory.make_vec_env``), seeded alike and given the same actions, return
the same transitions through several resets: discrete fields (terminated, truncated,
every int and bool info field and every mask) exactly, floats (observations, rewards,
float info fields) within ``ATOL`` (the batched world takes sqrt(dx^2 + dy^2 + dz^2)
where the simulator takes ``math.dist``, so a distance may differ in its last bit).
"""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import skytwin  # noqa: F401  (registers skytwin/Lawn-v0)
from skytwin.config import Config
from skytwin.env.factory import make_env, make_vec_env
from skytwin.env.vector import LawnVectorEnv
from skytwin.methods import METHODS, get_method, with_shield
from skytwin.suites import suite_config

ATOL = 1e-6
"""Floats agree to this (absolute; observations are float32 in [-1, 1])."""
N = 3
SLOTS = 40
"""A short episode, so that a test runs through several autoresets."""


def _quick(cfg: Config, slots: int = SLOTS) -> Config:
    """Short missions that end in every way: few GUs, little data, 40 slots."""
    return cfg.override({"mission.n_users": 3, "mission.data_mbit": 2.0, "slot.max_slots": slots})


def _pair(method, cfg):
    slots = cfg.slot.max_slots
    single = gym.vector.SyncVectorEnv(
        [lambda: make_env(method, cfg, max_episode_steps=slots) for _ in range(N)]
    )
    return single, make_vec_env(method, cfg, N, max_episode_steps=slots)


def _actions(rng: np.random.Generator, steps: int, ahead_share: float = 0.5) -> np.ndarray:
    """Some slots full speed up at heading 0 (at the target in a target frame, so
    missions complete), the others uniform; float32 like the action space."""
    ahead = np.tile([1.0, -1.0, 0.0], (steps, N, 1)) + rng.normal(0, 0.2, (steps, N, 3))
    uniform = rng.uniform(-1, 1, (steps, N, 3))
    pick = rng.random((steps, N, 1)) < ahead_share
    return np.clip(np.where(pick, ahead, uniform), -1, 1).astype(np.float32)


def assert_same_info(got: dict, want: dict, where: str) -> None:
    """Same keys; masks and discrete fields equal, floats within ATOL (nan == nan)."""
    assert set(got) == set(want), f"{where}: keys {set(got) ^ set(want)}"
    for key, value in want.items():
        if isinstance(value, dict):
            assert_same_info(got[key], value, f"{where}.{key}")
            continue
        g = np.asarray(got[key])
        assert g.shape == value.shape, f"{where}.{key}"
        if np.issubdtype(value.dtype, np.floating):
            np.testing.assert_allclose(g, value, rtol=0, atol=ATOL, err_msg=f"{where}.{key}")
        else:
            assert g.dtype == value.dtype, f"{where}.{key}: {g.dtype} != {value.dtype}"
            np.testing.assert_array_equal(g, value, err_msg=f"{where}.{key}")


def assert_same_run(method, cfg, steps: int = 130, seed: int = 7, ahead: float = 0.5) -> dict:
    """Step both with the same actions; return counts of how the episodes ended."""
    single, batched = _pair(method, cfg)
    obs_s, info_s = single.reset(seed=seed)
    obs_b, info_b = batched.reset(seed=seed)
    np.testing.assert_allclose(obs_b, obs_s, rtol=0, atol=ATOL)
    assert_same_info(info_b, info_s, "reset")
    ends = {"terminated": 0, "truncated": 0, "completed": 0}
    for t, action in enumerate(_actions(np.random.default_rng(seed), steps, ahead)):
        got, want = batched.step(action), single.step(action)
        np.testing.assert_allclose(got[0], want[0], rtol=0, atol=ATOL, err_msg=f"obs, step {t}")
        np.testing.assert_allclose(got[1], want[1], rtol=0, atol=ATOL, err_msg=f"reward {t}")
        np.testing.assert_array_equal(got[2], want[2], err_msg=f"terminated, step {t}")
        np.testing.assert_array_equal(got[3], want[3], err_msg=f"truncated, step {t}")
        assert_same_info(got[4], want[4], f"step {t}")
        ends["terminated"] += int(want[2].sum())
        ends["truncated"] += int(want[3].sum())
        ends["completed"] += int(want[4].get("completed", np.zeros(N, bool)).sum())
    return ends


PAPER = ["dt-td3", "td3", "dt-td3-ego", "td3-ego"]
"""The paper's state and the ego state, each with the twin and the snapshot shield."""

AXES = [
    "dt-td3-ego-safe",  # substitution
    "td3-ego-safe",
    "dt-td3-map-safe",  # maps, target frame, substitution, clamp
    "dt-td3-map-cone",
    "dt-td3-map-narrow",
    "dt-td3-ego-link",  # link entries, progress reward, clamp
    "dt-td3-ego-near",  # near entries, progress-time reward
    "dt-td3-ego-seen",  # unseen cells as walls
    "td3-ego-seen",
]


@pytest.mark.parametrize("name", PAPER)
def test_same_transitions_paper_and_ego_states(name):
    ends = assert_same_run(get_method(name), _quick(Config()))
    assert ends["truncated"] + ends["terminated"] >= N  # the run went through resets


@pytest.mark.parametrize("name", ["dt-td3", "dt-td3-ego-safe"])
def test_same_transitions_strict_shield(name):
    assert_same_run(with_shield(get_method(name), "strict"), _quick(Config()))


@pytest.mark.parametrize("name", AXES)
def test_same_transitions_every_wrapper_axis(name):
    assert_same_run(get_method(name), _quick(Config()), steps=90)


@pytest.mark.parametrize("name", ["dt-td3-ego-link", "td3"])
def test_same_transitions_on_a_hard_suite(name):
    """regulated-heavy: a 120 m ceiling, dense cities, a crash ends the mission."""
    cfg = _quick(suite_config("regulated-heavy"))
    assert_same_run(get_method(name), cfg, steps=90)


@pytest.mark.parametrize("footprint", ["disk"])
def test_same_transitions_with_the_disk_footprint(footprint):
    cfg = _quick(Config().override({"radio.footprint": footprint}))
    assert_same_run(get_method("dt-td3"), cfg, steps=60)


@pytest.mark.parametrize("model", ["3gpp-uma-av", "3gpp-rma-av"])
def test_same_transitions_under_a_3gpp_channel(model):
    cfg = _quick(Config().override({"radio.model": model}))
    assert_same_run(get_method("dt-td3-ego-safe"), cfg, steps=60)


def test_same_transitions_with_the_approach_reward():
    method = dataclasses.replace(get_method("dt-td3"), reward="paper-approach")
    assert_same_run(method, _quick(Config()), steps=60)


def test_same_transitions_without_fading_and_with_many_boxes():
    cfg = _quick(Config().override({"radio.fading": False, "city.n_buildings": 40}))
    assert_same_run(get_method("dt-td3-ego-safe"), cfg, steps=60)


def test_missions_complete_through_the_comparison():
    cfg = _quick(Config(), slots=120)
    ends = assert_same_run(get_method("dt-td3-ego-safe"), cfg, steps=260, ahead=0.95)
    assert ends["completed"] > 0 and ends["terminated"] > 0


# seeding ----------------------------------------------------------------------------
def _roll(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, *_ = env.step(a)
        out += [obs, reward]
    return out


def test_per_env_seeding_is_reproducible():
    cfg = _quick(Config())
    actions = _actions(np.random.default_rng(1), 60)
    a = _roll(LawnVectorEnv(N, config=cfg, state="ego"), 11, actions)
    b = _roll(LawnVectorEnv(N, config=cfg, state="ego"), 11, actions)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = _roll(LawnVectorEnv(N, config=cfg, state="ego"), 12, actions)
    assert not np.array_equal(a[0], c[0])


def test_mission_i_is_seeded_with_seed_plus_i_or_its_listed_seed():
    cfg = _quick(Config())
    env = LawnVectorEnv(N, config=cfg, state="ego")
    obs_int, _ = env.reset(seed=20)
    obs_list, _ = env.reset(seed=[22, 21, 20])
    np.testing.assert_array_equal(obs_list[::-1], obs_int)


def test_reset_mask_resets_only_those_missions():
    env = LawnVectorEnv(N, config=_quick(Config()), state="ego")
    first, _ = env.reset(seed=0)
    env.step(np.zeros((N, 3), np.float32))
    obs, info = env.reset(seed=0, options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(obs[0], first[0])
    assert not np.array_equal(obs[1], first[1])
    assert info["_served"].tolist() == [True, False, False]


def _mixed_single_run(method, cfg, seed: int, actions: np.ndarray) -> list:
    """One single env flying ``actions`` on ``training_scene`` cities, from ``seed``'s stream,
    reset the step after an end as next-step autoreset does (that step's action unused)."""
    from gymnasium.utils import seeding

    from skytwin.learning.method_run import training_scene

    env = make_env(method, cfg, max_episode_steps=cfg.slot.max_slots)
    env.unwrapped.np_random = seeding.np_random(seed)[0]
    obs, _ = env.reset(options=training_scene(method, env.unwrapped))
    out, ended = [obs], False
    for a in actions:
        if ended:
            obs, reward, ended = (
                env.reset(options=training_scene(method, env.unwrapped))[0],
                0.0,
                False,
            )
        else:
            obs, reward, terminated, truncated, _ = env.step(a)
            ended = terminated or truncated
        out += [obs, reward]
    return out


def test_obstacle_ratio_range_draws_the_training_cities_through_autoresets():
    """Mission i under ``obstacle_ratio_range`` flies what a single env seeded ``seed + i``
    flies with ``method_run.training_scene`` at every reset (the mixed-ratio training)."""
    method, cfg = get_method("dt-td3-ego-mix"), _quick(Config())
    actions = _actions(np.random.default_rng(3), 100)
    env = make_vec_env(method, cfg, N, max_episode_steps=cfg.slot.max_slots)
    opts = {"obstacle_ratio_range": method.train_obstacle_ratio}
    batched = [env.reset(seed=5, options=opts)[0]]
    resets = 0
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        batched += [obs, reward]
        resets += int((terminated | truncated).sum())
    assert resets >= N  # the comparison went through autoresets
    for i in range(N):
        single = _mixed_single_run(method, cfg, 5 + i, actions[:, i])
        for t, (got, want) in enumerate(zip(batched, single, strict=True)):
            np.testing.assert_allclose(got[i], want, rtol=0, atol=ATOL, err_msg=f"{i}, {t}")
    plain = make_vec_env(method, cfg, N, max_episode_steps=cfg.slot.max_slots)
    assert not np.array_equal(plain.reset(seed=5)[0], batched[0])  # the option drew others


# the vector entry point and its refusals ----------------------------------------------
def test_make_vec_returns_the_batched_env_with_next_step_autoreset():
    env = gym.make_vec("skytwin/Lawn-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(env, LawnVectorEnv)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert env.max_episode_steps == 500
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 2, 100, 100) and env.observation_space.contains(obs)
    obs, reward, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and reward.shape == (4,)


def test_copy_false_returns_the_kept_array_copy_true_a_fresh_one():
    kept = LawnVectorEnv(2, state="ego", copy=False)
    obs, _ = kept.reset(seed=0)
    again, *_ = kept.step(np.zeros((2, 3), np.float32))
    assert again is obs
    fresh = LawnVectorEnv(2, state="ego")
    obs, _ = fresh.reset(seed=0)
    before = obs.copy()
    fresh.step(np.ones((2, 3), np.float32))
    np.testing.assert_array_equal(obs, before)


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"residual": "glide-safe"}, "residual"),
        ({"state": "maps-veto"}, "maps-veto"),
        ({"config": Config().override({"sensing.model": "isac"})}, "sensing.model"),
        (
            {
                "config": Config().override(
                    {"radio.model": "3gpp-uma-av", "radio.los": "probability"}
                )
            },
            "radio.los",
        ),
        ({"render_mode": "rgb_array"}, "render"),
        ({"reward": "nonsense"}, "reward"),
        ({"state": "ego", "frame": "cone"}, "target frame"),
    ],
)
def test_what_is_not_batched_is_refused_by_name(kwargs, named):
    with pytest.raises(ValueError, match=named):
        LawnVectorEnv(2, **kwargs)


def test_every_residual_method_is_refused_through_the_registry():
    residual = [m for m in METHODS.values() if m.learned and m.residual]
    assert residual
    with pytest.raises(ValueError, match="residual"):
        make_vec_env(residual[0], Config(), 2)


def test_bad_actions_are_refused():
    env = LawnVectorEnv(2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0, 0, 0], [np.nan, 0, 0]]))
