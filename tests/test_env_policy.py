"""The task is solvable (a scripted policy completes missions) and renders a top view."""

import numpy as np
import pytest
from scripted_policies import ClimbAndGo, displacement_to_action, run_episode

from skytwin.config import Config
from skytwin.env.lawn import LawnEnv
from skytwin.world.kinematics import propose_move

CFG = Config()


@pytest.mark.parametrize("delta", [(30.0, -12.0, 5.0), (0.0, 0.0, 48.0), (-20.0, 40.0, -10.0)])
def test_displacement_to_action_inverts_the_kinematics(delta):
    action = displacement_to_action(np.array(delta), CFG)
    end, _ = propose_move(np.zeros(3), action, CFG.uav.v_max_mps, CFG.slot.slot_s)
    np.testing.assert_allclose(end, delta, atol=1e-4)


def test_climb_and_go_completes_missions_in_strict_mode():
    env = LawnEnv(shield="strict")  # 100 of seeds 0..99 complete when written
    results = [run_episode(env, ClimbAndGo(), seed=seed) for seed in range(20)]
    assert all(r["completed"] for r in results)
    assert all(r["crashes"] == 0 and r["gus_served"] == 10 for r in results)
    assert all(r["slots"] < CFG.slot.max_slots for r in results)


def test_rgb_array_render_draws_the_mission():
    env = LawnEnv(shield="twin", render_mode="rgb_array")
    env.reset(seed=0)
    blank = env.render()
    policy = ClimbAndGo()
    for _ in range(10):
        env.step(policy(env))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (512, 512, 3)
    assert (frame != blank).any(axis=2).sum() > 100  # the UAV moved, the trail grew
    assert LawnEnv().render() is None  # no render mode: nothing drawn
