"""The substituting shield of the *-safe methods."""

import numpy as np

from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.env.substitute import candidate_actions
from skytwin.methods import get_method
from skytwin.world.kinematics import action_to_command


def test_candidates_keep_speed_and_turn_in_22_5_degree_steps():
    a = np.array([0.4, -0.3, 0.9], np.float32)
    cands = candidate_actions(a)
    np.testing.assert_array_equal(cands[0], a)
    assert len(cands) == 1 + 2 * 15 + 2
    headings = {round(float(action_to_command(c, 40.0)[2]) * 8 / np.pi) % 16 for c in cands[1:16]}
    assert len(headings) == 15  # every other heading of the 16, once
    assert all(c[0] == a[0] for c in cands[:-1])  # same speed until hovering
    assert cands[-1][0] == -1.0  # hover: zero speed
    assert all(np.all(np.abs(c) <= 1.0) for c in cands)


def test_safe_method_never_has_a_move_cancelled():
    cfg = Config().override({"slot.max_slots": 40})
    env = make_env(get_method("dt-td3-ego-safe"), cfg)
    env.reset(seed=3)
    down = np.array([1.0, 1.0, 0.0], np.float32)  # straight down from 20 m: always vetoed
    for _ in range(40):
        _, _, term, trunc, info = env.step(down)
        assert not info["averted"]
        if term or trunc:
            break
    assert info["substitutions"] >= 1
    plain = make_env(get_method("dt-td3-ego"), cfg)
    plain.reset(seed=3)
    assert plain.step(down)[4]["averted"]
