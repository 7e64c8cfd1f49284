"""A cancelled move made visible in the paper's state (our one change, not the paper's).

The paper's shield cancels an unsafe move and the UAV hovers; with the literal state
nothing then changes, so a deterministic actor sees the same s^t and repeats the same
cancelled move for the rest of the episode (the repeat trap: the fixed action
(1, -1, 0) completes 0 % of the paper's cities with about 498 moves averted). The
smallest fix keeps the state's shape and the networks as they are: after a slot whose
move was cancelled, the UAV's sensing disk in S2 (value z / z_max on its free cells) is
drawn with the opposite sign. S2 is otherwise never negative, so the flag is unambiguous,
and the actor can learn to do something else after a veto.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skytwin.env.observation import disk_full
from skytwin.twin.footprint import sensing_radius_m


def flag_veto(obs: np.ndarray, cfg: Any, position_m: np.ndarray) -> np.ndarray:
    """A copy of the (2, m, n) state ``obs`` with S2's sensing disk negated."""
    z = float(position_m[2])
    value = np.float32(z / cfg.uav.z_max_m)
    radius = sensing_radius_m(z, cfg.radio.beta_sen_rad, cfg.radio.footprint)
    disk = disk_full(cfg, np.asarray(position_m, dtype=float), radius) & (obs[1] == value)
    out = obs.copy()
    out[1][disk] = -value
    return out


class VetoInState(gym.Wrapper):
    """After a cancelled move, S2's sensing disk reads ``-z / z_max`` (module docstring)."""

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        """Step the env; flag the state when the shield cancelled the move."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        base = self.env.unwrapped
        if base.last_outcome is not None and base.last_outcome.averted:
            obs = flag_veto(obs, base.cfg, np.asarray(base.sim.position_m, dtype=float))
        return obs, reward, terminated, truncated, info
