"""The env passes Gymnasium's and Stable-Baselines3's env checkers in every shield mode."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import skytwin  # noqa: F401  (registers skytwin/Lawn-v0)
from skytwin.env.lawn import LawnEnv


@pytest.mark.parametrize("shield", ["twin", "snapshot", "strict"])
def test_gymnasium_check_env(shield):
    env = gym.make("skytwin/Lawn-v0", shield=shield, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.observation_space.shape == (2, 100, 100) and obs.dtype == np.float32
    assert env.action_space.shape == (3,) and env.action_space.dtype == np.float32


@pytest.mark.parametrize("shield", ["twin", "snapshot", "strict"])
def test_stable_baselines3_check_env(shield):
    with warnings.catch_warnings():
        # SB3 notes that a (2, m, n) float map is not a uint8 image; that is by design.
        warnings.filterwarnings("ignore", message=".*image.*")
        sb3_check_env(LawnEnv(shield=shield), warn=True)


def test_observations_stay_in_the_space_under_random_actions():
    env = LawnEnv(shield="snapshot")
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(200):
        obs, reward, *_ = env.step(rng.uniform(-1, 1, 3))
        assert env.observation_space.contains(obs) and np.isfinite(reward)
