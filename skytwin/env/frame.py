"""The target-relative heading frame, an action wrapper (our change, not the paper's).

The paper's third action component is an absolute heading, psi_hor = pi (a_3 + 1): a
tanh actor saturates it at +-1 (measured: the faithful actors fly one direction in
every state), and -1 and +1 are the same direction. In the target frame a_3 is the
heading relative to the bearing of the target GU (the first unserved one of the
schedule): psi_hor = bearing + pi a_3, so a_3 = 0 flies straight at the target and
the saturated ends mean "away". Speed and vertical angle are unchanged. The bearing is
computed from what the paper's state already shows (the UAV and the scheduled GUs).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


def target_bearing_rad(sim: Any) -> float:
    """Horizontal bearing from the UAV to the target GU [rad] (0 when none is left)."""
    k = sim.target_user()
    if k < 0:
        return 0.0
    d = np.asarray(sim.scene.users_m[k][:2]) - np.asarray(sim.position_m[:2])
    return float(np.arctan2(d[1], d[0]))


def absolute_action(action: np.ndarray, bearing_rad: float) -> np.ndarray:
    """The env's action for a target-frame one: heading pi * a_3 from ``bearing_rad``.

    Args:
        action: (3,) target-frame action in [-1, 1].
        bearing_rad: bearing of the target GU [rad].

    Returns:
        (3,) float32 env action; the env maps a_3 to psi_hor = pi * (a_3 + 1).
    """
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    psi = (bearing_rad + np.pi * a[2]) % (2.0 * np.pi)
    return np.array([a[0], a[1], psi / np.pi - 1.0], dtype=np.float32)


class TargetFrame(gym.ActionWrapper):
    """Actions in the target frame around any env whose ``unwrapped.sim`` flies the UAV."""

    def action(self, action: np.ndarray) -> np.ndarray:
        """The absolute action for ``action`` at the current slot."""
        return absolute_action(action, target_bearing_rad(self.env.unwrapped.sim))
