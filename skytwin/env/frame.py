"""Target-relative heading frames, an action wrapper (our change, not the paper's).

The paper's third action component is an absolute heading, psi_hor = pi (a_3 + 1): a
tanh actor saturates it at +-1 (measured: the faithful actors fly one direction in
every state), and -1 and +1 are the same direction. In the target frame a_3 is the
heading relative to the bearing of the target GU (the first unserved one of the
schedule): psi_hor = bearing + pi a_3, so a_3 = 0 flies straight at the target and
the saturated ends mean "away". Speed and vertical angle are unchanged. The bearing is
computed from what the paper's state already shows (the UAV and the scheduled GUs).

The ``cone`` frame narrows the range to psi_hor = bearing + (pi / 4) a_3: even a
saturated heading then approaches the target (at 45 degrees); turning further, around
an obstacle, is left to the substituting shield (it turns by up to 180 degrees).
The ``narrow`` frame (+-15 degrees) bounds the detour of a saturated heading at
1 / cos(15 deg) - 1 = 3.5 % of the distance flown, where the cone's is 41 %.

Measured: in the ``target`` frame the map-state actor's a_3 drifted to -0.9 (flying
away from the target) within 40 episodes, twice (see docs/results.md).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

FRAME_WIDTH_RAD = {"target": math.pi, "cone": math.pi / 4, "narrow": math.pi / 12}
"""Heading frames relative to the target: the turn |psi_hor - bearing| at a_3 = +-1."""


def target_bearing_rad(sim: Any) -> float:
    """Horizontal bearing from the UAV to the target GU [rad] (0 when none is left)."""
    k = sim.target_user()
    if k < 0:
        return 0.0
    d = np.asarray(sim.scene.users_m[k][:2]) - np.asarray(sim.position_m[:2])
    return float(np.arctan2(d[1], d[0]))


def absolute_action(
    action: np.ndarray, bearing_rad: float, width_rad: float = math.pi
) -> np.ndarray:
    """The env's action for a target-frame one: heading width * a_3 from ``bearing_rad``.

    Args:
        action: (3,) target-frame action in [-1, 1].
        bearing_rad: bearing of the target GU [rad].
        width_rad: the turn at a_3 = +-1 (pi: the ``target`` frame).

    Returns:
        (3,) float32 env action; the env maps a_3 to psi_hor = pi * (a_3 + 1).
    """
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    psi = (bearing_rad + width_rad * a[2]) % (2.0 * np.pi)
    return np.array([a[0], a[1], psi / np.pi - 1.0], dtype=np.float32)


class TargetFrame(gym.ActionWrapper):
    """Actions in a target frame around any env whose ``unwrapped.sim`` flies the UAV.

    Args:
        env: the env (absolute actions).
        frame: ``"target"`` or ``"cone"`` (:data:`FRAME_WIDTH_RAD`).
    """

    def __init__(self, env: gym.Env, frame: str = "target") -> None:
        super().__init__(env)
        if frame not in FRAME_WIDTH_RAD:
            raise ValueError(f"frame = {frame!r}; allowed: {', '.join(FRAME_WIDTH_RAD)}")
        self.width_rad = FRAME_WIDTH_RAD[frame]

    def action(self, action: np.ndarray) -> np.ndarray:
        """The absolute action for ``action`` at the current slot."""
        bearing = target_bearing_rad(self.env.unwrapped.sim)
        return absolute_action(action, bearing, self.width_rad)
