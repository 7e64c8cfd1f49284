"""The one-change wrappers of the fair trial (issue 35): r5 replaced, a veto in the state."""

import math

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.env.lawn import LawnEnv
from skytwin.env.observation import disk_full
from skytwin.env.progress_reward import APPROACH_WEIGHT, ApproachForR5, paper_with_approach
from skytwin.env.veto_flag import VetoInState
from skytwin.twin.footprint import sensing_radius_m

CFG = Config()
UP_AT_CEILING = np.array([1.0, -1.0, 0.0], dtype=np.float32)  # full speed straight up


def test_paper_with_approach_is_the_paper_reward_with_r5_swapped():
    terms = {"r1": -100.0, "r2": -3.0, "r3": -0.05, "r4": 40.0, "r5": 144.0, "r6": 2.5, "r7": 0.0}
    expected = math.tanh(0.5 * (-100.0 - 3.0 - 0.05 + 40.0 + 0.07 + 2.5))
    assert paper_with_approach(terms, 0.07) == pytest.approx(expected, rel=1e-12)
    done = terms | {"r7": 380.0}
    assert paper_with_approach(done, 0.07) == pytest.approx(expected + 380.0, rel=1e-12)


def test_the_wrapped_env_pays_the_approach_in_place_of_r5():
    env = ApproachForR5(LawnEnv(shield="twin"))
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    step_m = CFG.uav.v_max_mps * CFG.slot.slot_s
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        out = env.unwrapped.last_outcome
        closed = float(out.target_dist_before_m) - float(out.target_dist_after_m)
        approach = APPROACH_WEIGHT * closed / step_m
        terms = info["reward_terms"]
        rest = sum(terms[f"r{i}"] for i in (1, 2, 3, 4, 6))
        assert reward == pytest.approx(math.tanh(0.5 * (rest + approach)) + terms["r7"])
        assert abs(approach) <= APPROACH_WEIGHT + 1e-9  # one slot closes at most v_max delta_s
        if terminated or truncated:
            break


def test_a_cancelled_move_negates_the_sensing_disk_and_nothing_else():
    """Straight up at full speed: vetoed once the next move would pass the ceiling."""
    plain = LawnEnv(shield="twin")
    env = VetoInState(LawnEnv(shield="twin"))
    obs_plain, _ = plain.reset(seed=5)
    obs, _ = env.reset(seed=5)
    np.testing.assert_array_equal(obs, obs_plain)
    averted_seen = 0
    for _ in range(8):
        obs_plain, *_ = plain.step(UP_AT_CEILING)
        obs, *_ = env.step(UP_AT_CEILING)
        sim = env.unwrapped.sim
        pos = np.asarray(sim.position_m, dtype=float)
        if not env.unwrapped.last_outcome.averted:
            np.testing.assert_array_equal(obs, obs_plain)
            assert obs[1].min() >= 0.0
            continue
        averted_seen += 1
        value = np.float32(pos[2] / CFG.uav.z_max_m)
        disk = disk_full(CFG, pos, sensing_radius_m(pos[2], CFG.radio.beta_sen_rad))
        free = disk & (obs_plain[1] == value)
        assert free.sum() > 0
        np.testing.assert_array_equal(obs[1] < 0, free)
        np.testing.assert_array_equal(obs[1][free], -value)
        np.testing.assert_array_equal(obs[1][~free], obs_plain[1][~free])
        np.testing.assert_array_equal(obs[0], obs_plain[0])
    assert averted_seen >= 3  # 20 m + 48 m a slot reaches 140 m in 3 slots, then vetoes


def test_each_variant_changes_exactly_one_axis_of_its_faithful_base():
    import dataclasses

    from skytwin.methods import METHODS, ONE_CHANGES

    variants = [m for m in METHODS.values() if m.one_change]
    assert len(variants) == 2 * len(ONE_CHANGES)
    ignore = {"name", "description", "one_change", "tags"}  # tags are not axes
    for m in variants:
        base = METHODS[m.name.rsplit("-", 1)[0]]
        assert base.faithful and not m.faithful
        diff = {
            f.name
            for f in dataclasses.fields(m)
            if f.name not in ignore and getattr(m, f.name) != getattr(base, f.name)
        }
        assert diff == set(ONE_CHANGES[m.name.rsplit("-", 1)[1]][1]), m.name
