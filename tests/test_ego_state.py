"""The egocentric state and action of the *-ego methods."""

import math

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.env.ego_state import (
    HALF_WINDOW_CELLS,
    absolute_action,
    ego_dim,
    ego_vector,
    local_window,
)
from skytwin.env.factory import make_env
from skytwin.methods import get_method
from skytwin.world.kinematics import action_to_command


@pytest.mark.parametrize("bearing", [0.0, 1.0, -2.5, math.pi])
@pytest.mark.parametrize("offset", [-0.75, -0.2, 0.0, 0.4, 0.99])
def test_relative_heading_is_bearing_plus_pi_a3(bearing, offset):
    env_action = absolute_action(np.array([0.3, -0.2, offset]), bearing)
    _, _, psi_hor = action_to_command(env_action, 40.0)
    want = (bearing + math.pi * offset) % (2 * math.pi)
    assert math.isclose(math.cos(psi_hor), math.cos(want), abs_tol=1e-5)
    assert math.isclose(math.sin(psi_hor), math.sin(want), abs_tol=1e-5)
    np.testing.assert_allclose(env_action[:2], [0.3, -0.2], atol=1e-7)


def test_local_window_by_hand():
    heights = np.zeros((20, 20))
    heights[5, 6] = 120.0
    pos = np.array([55.0, 55.0, 100.0])  # cell (5, 5)
    win = local_window(heights, pos, np.array([10.0, 10.0]))
    w = HALF_WINDOW_CELLS
    assert win.shape == (2 * w + 1, 2 * w + 1)
    assert win[w, w + 1] == pytest.approx((120 - 100) / 50)  # the building, one cell in +y
    assert win[w, w] == -1.0  # empty ground 100 m below: clipped
    assert np.all(win[: w - 5, :] == 1.0)  # beyond the x = 0 edge: a wall


def test_ego_vector_in_bounds_and_points_at_target():
    env = make_env(get_method("dt-td3-ego"), Config())
    obs, _ = env.reset(seed=4)
    assert obs.shape == (ego_dim(),) == (240,) and env.observation_space.contains(obs)
    sim = env.unwrapped.sim
    k = sim.target_user()
    d = (sim.scene.users_m[k][:2] - sim.position_m[:2]) / 1000.0
    np.testing.assert_allclose(obs[:2], d, atol=1e-6)
    np.testing.assert_array_equal(obs, ego_vector(sim))
    for _ in range(5):  # heading 0 relative to the bearing: the target gets closer
        before = obs[2]
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        assert obs[2] < before or sim.target_user() != k


def test_memory_changes_while_blocked():
    env = make_env(get_method("dt-td3-ego"), Config())
    obs, _ = env.reset(seed=2)
    assert list(obs[10:15]) == [-1.0, -1.0, 0.0, 0.0, 0.0]
    down = np.array([1.0, 1.0, 0.0], np.float32)  # straight down from 20 m: below z_min
    seen = []
    for _ in range(3):
        obs, _, _, _, info = env.step(down)
        assert info["averted"]
        seen.append(obs[10:15].copy())
    assert [s[0] for s in seen] == [1.0, 1.0, 1.0]
    assert seen[0][1] < seen[1][1] < seen[2][1]  # the stuck counter grows
    np.testing.assert_allclose(seen[0][2:], down)


def test_map_state_is_the_paper_state_under_any_wrapper():
    cfg = Config()
    maps_env = make_env(get_method("dt-td3"), cfg)
    ego_env = make_env(get_method("dt-td3-ego"), cfg)
    obs_maps, _ = maps_env.reset(seed=5)
    obs_ego, _ = ego_env.reset(seed=5)
    assert obs_ego.shape == (ego_dim(),)
    np.testing.assert_array_equal(maps_env.unwrapped.map_state(), obs_maps)
    np.testing.assert_array_equal(ego_env.unwrapped.map_state(), obs_maps)  # same scene
