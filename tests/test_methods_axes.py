"""The registry's axes: scripted yardsticks, the target frame, the map-state variant."""

import math

import numpy as np

from skytwin.agents.policies import ConstantPolicy, load_policy
from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.env.frame import TargetFrame, absolute_action
from skytwin.env.substitute import SafeSubstitution
from skytwin.methods import METHODS, SCRIPTED, yardstick
from skytwin.rollout import fly
from skytwin.world.city import scene_from_seed


def test_only_the_paper_s_four_are_faithful():
    assert {n for n, m in METHODS.items() if m.faithful} == {"dt-td3", "td3", "dt-ddpg", "ddpg"}


def test_select_is_every_method_that_matches_in_registry_order_and_refuses_unknowns():
    import pytest

    from skytwin.methods import MethodError, select, tagged

    names = list(METHODS)
    for query, test in (
        ({"kind": "planner", "without": ("reference",)},
         lambda m: m.kind == "planner" and not m.name.startswith("planner-oracle")),
        ({"kind": "learned", "algo": "ddpg", "shield": "twin"},
         lambda m: m.learned and m.algo == "ddpg" and m.shield == "twin"),
        ({"tags": ("planner", "reference")}, lambda m: m.name.startswith("planner-oracle")),
        ({"where": lambda m: m.rule is not None}, lambda m: m.rule is not None),
    ):  # fmt: skip
        got = select(**query)
        assert set(got) == {n for n, m in METHODS.items() if test(m)} and got
        assert list(got) == sorted(got, key=names.index)
    assert select(tags=("paper",)) == tuple(tagged("paper")) == ("dt-td3", "td3", "dt-ddpg", "ddpg")
    assert set(select(kind="scripted")) == set(SCRIPTED)
    with pytest.raises(MethodError, match="'nonsense'.*allowed: paper"):
        select(tags=("nonsense",))
    with pytest.raises(MethodError, match="'colour'.*allowed: action"):
        select(colour="red")


def test_each_learned_family_has_the_yardstick_of_its_env():
    assert yardstick(METHODS["dt-td3"]).name == "scripted"
    assert yardstick(METHODS["ddpg-ego-safe"]).name == "scripted-ego-safe"
    assert yardstick(METHODS["dt-td3-map-safe"]).name == "scripted-map-safe"
    assert yardstick(METHODS["dt-td3-map-cone"]).name == "scripted-map-cone"
    assert yardstick(METHODS["dt-td3-map-narrow"]).name == "scripted-map-narrow"
    assert yardstick(METHODS["dt-td3-ego-mix"]).name == "scripted-ego-safe"  # same env
    assert yardstick(METHODS["td3-ego-link"]).name == "scripted-ego-link"
    assert yardstick(METHODS["dt-td3-ego-near"]) is None  # own state; hard.py pairs it by name
    assert yardstick(METHODS["dt-td3-ego"]) is None  # no scripted method in that env
    assert set(SCRIPTED) == {
        "scripted",
        "scripted-ego-safe",
        "scripted-map-safe",
        "scripted-map-cone",
        "scripted-map-narrow",
        "scripted-ego-link",
        "scripted-ego-glide",
        "scripted-ego-glide-safe",
    }


def test_a_scripted_policy_ignores_its_observation():
    policy = load_policy(METHODS["scripted-map-safe"], Config())
    assert isinstance(policy, ConstantPolicy)
    a = policy.act(np.zeros((2, 100, 100), np.float32))
    b = policy.act(np.ones((2, 100, 100), np.float32))
    assert np.array_equal(a, b) and np.array_equal(a, [1.0, -1.0, 0.0])


def test_the_map_safe_env_keeps_the_paper_s_state_and_clamps():
    env = make_env(METHODS["dt-td3-map-safe"], Config())
    assert isinstance(env, TargetFrame) and isinstance(env.env, SafeSubstitution)
    assert env.observation_space.shape == (2, 100, 100)
    assert env.unwrapped.cfg.uav.boundary == "clamp"
    assert make_env(METHODS["dt-td3"], Config()).unwrapped.cfg.uav.boundary == "veto"


def test_heading_zero_in_the_target_frame_flies_straight_at_the_target():
    cfg = Config()
    env = make_env(METHODS["dt-td3-map-safe"], cfg)
    env.reset(seed=5, options={"scene": scene_from_seed(cfg, 5)})
    sim = env.unwrapped.sim
    target = sim.scene.users_m[sim.target_user()]

    def horizontal_gap():
        return math.dist(sim.position_m[:2], target[:2])

    before = horizontal_gap()
    env.step(np.array([1.0, 0.0, 0.0], np.float32))  # level, full speed, at the target
    assert math.isclose(before - horizontal_gap(), 48.0, abs_tol=1e-6)


def test_absolute_action_turns_the_heading_by_pi_a3():
    for bearing in (0.0, 1.0, -2.5):
        for a3 in (-0.5, 0.0, 0.25):
            a = absolute_action(np.array([0.3, 0.1, a3]), bearing)
            psi = (a[2] + 1.0) * math.pi
            assert math.isclose(math.cos(psi), math.cos(bearing + math.pi * a3), abs_tol=1e-5)
            assert math.isclose(math.sin(psi), math.sin(bearing + math.pi * a3), abs_tol=1e-5)


def test_substitutions_split_into_boundary_and_obstacle():
    cfg = Config()
    env = make_env(METHODS["scripted-ego-safe"], cfg)
    policy = load_policy(METHODS["scripted-ego-safe"], cfg)
    for seed in (0, 1):
        row = fly(env, policy, scene_from_seed(cfg, 10**6 + seed), seed=seed)
        assert row["substitutions"] == row["substitutions_boundary"] + row["substitutions_obstacle"]
        assert row["substitutions_boundary"] > 0  # straight up at the ceiling, every slot


def test_with_the_clamp_the_fixed_action_needs_no_boundary_substitution():
    cfg = Config()
    env = make_env(METHODS["scripted-map-safe"], cfg)
    row = fly(env, load_policy(METHODS["scripted-map-safe"], cfg), scene_from_seed(cfg, 10**6))
    assert row["substitutions_boundary"] == 0 and row["clamps"] > 0 and row["completed"]


def test_the_cone_frame_never_turns_more_than_45_degrees_from_the_target():
    for bearing in (0.3, -2.0):
        for a3 in (-1.0, -0.4, 1.0):
            a = absolute_action(np.array([1.0, 0.0, a3]), bearing, math.pi / 4)
            psi = (a[2] + 1.0) * math.pi
            turn = math.atan2(math.sin(psi - bearing), math.cos(psi - bearing))
            assert abs(turn) <= math.pi / 4 + 1e-6 and math.isclose(
                turn, math.pi / 4 * a3, abs_tol=1e-5
            )


def test_pairs_and_families_come_from_the_axes():
    """The paper's orderings are pairs differing on one axis only; every method sits in
    exactly one family, with its yardstick when it has one."""
    import dataclasses

    from skytwin.methods import METHODS, families, paired, yardstick

    dt = paired("shield", "twin", "snapshot")
    algo = paired("algo", "td3", "ddpg")
    assert {("dt-td3", "td3"), ("dt-ddpg", "ddpg")} <= set(dt)
    assert {("dt-td3", "dt-ddpg"), ("td3", "ddpg")} <= set(algo)
    for (a, b), axis in [*((p, "shield") for p in dt), *((p, "algo") for p in algo)]:
        differ = [f.name for f in dataclasses.fields(METHODS[a])
                  if getattr(METHODS[a], f.name) != getattr(METHODS[b], f.name)]  # fmt: skip
        assert set(differ) == {"name", "description", axis}, (a, b)
    groups = families()
    flat = [n for g in groups for n in g]
    assert sorted(flat) == sorted(METHODS) and len(flat) == len(set(flat))
    for group in groups[:-1]:
        for name in group:
            y = yardstick(METHODS[name])
            assert y is None or y.name in group
