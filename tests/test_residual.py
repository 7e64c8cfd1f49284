"""Residual actions on a rule (skytwin.env.residual): a zero correction flies the rule."""

import dataclasses

import numpy as np
import pytest

from skytwin.agents.policies import ConstantPolicy, load_policy, rule_policy, teacher_policy
from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.methods import get_method
from skytwin.rollout import fly
from skytwin.world.city import scene_from_seed

CFG = Config().override({"mission.n_users": 3, "mission.data_mbit": 20.0, "uav.z_max_m": 120.0})
RESIDUAL = dataclasses.replace(
    get_method("dt-td3-ego-seen"), name="res-test", teacher=None, residual="glide-safe"
)


def _traced(env, policy, scene, seed):
    """The positions after every slot, and the metrics."""
    trace = []
    metrics = fly(env, policy, scene, seed=seed,
                  on_step=lambda e: trace.append(e.unwrapped.sim.position_m.copy()))  # fmt: skip
    return np.array(trace), metrics


def test_a_zero_correction_flies_the_rule_slot_for_slot():
    rule = get_method("scripted-ego-glide-safe")
    for seed in (3, 4):
        scene = scene_from_seed(CFG, seed)
        alone, paths = fly(make_env(rule, CFG), load_policy(rule, CFG), scene, seed=seed), {}
        for name, method, policy in (
            ("rule", rule, load_policy(rule, CFG)),
            ("residual", RESIDUAL, ConstantPolicy((0.0, 0.0, 0.0))),
        ):
            paths[name] = _traced(make_env(method, CFG), policy, scene, seed)
        residual = dict(paths["residual"][1])
        assert residual.pop("rule_fallbacks") == 0  # a zero correction never stalls the rule
        assert paths["rule"][1] == residual == alone
        np.testing.assert_array_equal(paths["rule"][0], paths["residual"][0])
        assert alone["completed"]
        turned = fly(make_env(RESIDUAL, CFG), ConstantPolicy((0.0, 0.0, 0.5)), scene, seed=seed)
        assert turned["path_length_m"] != alone["path_length_m"]


def test_the_observation_ends_with_the_rules_action_and_the_correction_is_scaled_and_clipped():
    env = make_env(RESIDUAL, CFG)
    inner = env.env.observation_space.shape[0]
    assert env.observation_space.shape == (inner + 3,)
    obs, _ = env.reset(seed=5, options={"scene": scene_from_seed(CFG, 5)})
    rule = rule_policy("glide-safe")
    rule.reset(env)
    base = np.clip(rule.act(obs, env), -1, 1)
    np.testing.assert_allclose(obs[inner:], base, atol=1e-6)
    assert env.observation_space.contains(obs)
    a = np.array([1.0, -1.0, 0.4])
    want = np.clip(base + env.scale * a, -1, 1)
    np.testing.assert_allclose(env.env_action(a), want)
    assert np.all(np.abs(env.env_action(np.array([1.0, 1.0, 1.0]) * 50)) <= 1.0)


def test_a_residual_method_starts_from_a_zero_correction_and_bad_scales_are_refused():
    from skytwin.env.residual import ResidualRule

    np.testing.assert_array_equal(teacher_policy(RESIDUAL).act(None), np.zeros(3))
    assert teacher_policy(get_method("dt-td3-ego-seen")).__class__.__name__ == "SafeGlidePolicy"
    assert teacher_policy(get_method("dt-td3-ego-link")) is None
    inner = make_env(get_method("dt-td3-ego-seen"), CFG)
    with pytest.raises(ValueError, match="residual scale 0.0"):
        ResidualRule(inner, rule_policy("glide-safe"), scale=0.0)


def test_a_correction_that_holds_the_uav_against_the_rule_hands_over_after_stall_slots():
    from skytwin.env.residual import STALL_SLOTS, ResidualRule

    inner = make_env(get_method("dt-td3-ego-seen"), CFG)
    slow = ResidualRule(inner, ConstantPolicy((-0.5, 0.0, 0.0)))  # the rule: a quarter speed
    slow.reset(seed=1, options={"scene": scene_from_seed(CFG, 1)})
    sim, hold = slow.unwrapped.sim, np.array([-1.0, 0.0, 0.0])  # cancels the rule's speed
    moved, fallbacks = [], []
    for _ in range(2 * (STALL_SLOTS + 1)):
        start = sim.position_m.copy()
        info = slow.step(hold)[-1]
        moved.append(bool(np.linalg.norm(sim.position_m - start) > 0.5))
        fallbacks.append(info["rule_fallbacks"])
    cycle = [False] * STALL_SLOTS + [True]
    assert moved == cycle * 2
    assert fallbacks == [0] * STALL_SLOTS + [1] + [1] * STALL_SLOTS + [2]
    hover = ResidualRule(inner, ConstantPolicy((-1.0, 0.0, 0.0)))  # the rule's own hover
    hover.reset(seed=1, options={"scene": scene_from_seed(CFG, 1)})
    infos = [hover.step(hold)[-1] for _ in range(2 * STALL_SLOTS)]
    assert infos[-1]["rule_fallbacks"] == 0
