"""Scripted test policies for ``skytwin/Lawn-v0``: test oracles (moved here from the
package: they are used only by the tests; the scripted yardsticks are ``skytwin.methods``).

They read the simulator behind the env (``env.unwrapped.sim``: the UAV position, the
GUs, the schedule, what is served); they never read the true city.

- :func:`displacement_to_action`: the action that flies a wanted displacement.
- :class:`ClimbAndGo` (``reset(env)``, then ``act(obs, env)`` or ``policy(env)``):
  climb straight up to a cruise altitude, then fly at full speed towards the point
  above the target GU (first unserved in the schedule) and hover there; when the
  shield averts a move, turn the heading by the next detour angle (+45, -45, +90,
  -90, ... degrees) and keep that detour for a few slots.
- :func:`run_episode`: reset, fly a policy to the episode's end, return the final info.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from skytwin.config import Config

DETOURS_DEG = (0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0)


def displacement_to_action(delta_m: np.ndarray, cfg: Config) -> np.ndarray:
    """(3,) float32 action flying ``delta_m`` (3,) [m] in one slot, capped at v_max.

    The inverse of ``skytwin.world.kinematics.propose_move`` for reachable moves.
    """
    d = np.asarray(delta_m, dtype=float)
    dist = float(np.linalg.norm(d))
    if dist == 0.0:
        return np.array([-1.0, 0.0, 0.0], dtype=np.float32)
    speed = min(cfg.uav.v_max_mps, dist / cfg.slot.slot_s)
    psi_ver = math.acos(max(-1.0, min(1.0, d[2] / dist)))
    psi_hor = math.atan2(d[1], d[0]) % (2.0 * math.pi)
    u = np.array([speed / cfg.uav.v_max_mps, psi_ver / math.pi, psi_hor / (2.0 * math.pi)])
    return (2.0 * u - 1.0).astype(np.float32)


def _rotate_xy(delta_m: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotate the horizontal part of a (3,) vector by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    x, y, z = delta_m
    return np.array([c * x - s * y, s * x + c * y, z])


class ClimbAndGo:
    """Climb, then head for the target GU, with simple detours when a move is averted.

    Args:
        cruise_z_m: cruise altitude [m]; None means ``z_max - 2 m``.
        hold_slots: slots a successful detour is kept before trying the direct heading.
    """

    def __init__(self, cruise_z_m: float | None = None, hold_slots: int = 3) -> None:
        self.cruise_z_m = cruise_z_m
        self.hold_slots = hold_slots
        self.reset()

    def reset(self, env: Any = None) -> None:
        """Forget the detour state (call at each episode start; ``env`` is not needed)."""
        self._detour = 0
        self._hold = 0
        self._averted_seen = 0
        self._climbed = False

    def __call__(self, env: Any) -> np.ndarray:
        """The action for the env's current slot."""
        sim = env.unwrapped.sim
        cfg = sim.cfg
        cruise = self.cruise_z_m if self.cruise_z_m is not None else cfg.uav.z_max_m - 2.0
        self._update_detour(sim)
        pos = np.asarray(sim.position_m, dtype=float)
        if not self._climbed and pos[2] < cruise - 1e-6:
            return displacement_to_action(np.array([0.0, 0.0, cruise - pos[2]]), cfg)
        self._climbed = True
        k = sim.target_user()
        if k < 0:
            return displacement_to_action(np.zeros(3), cfg)
        goal = np.array([sim.scene.users_m[k][0], sim.scene.users_m[k][1], cruise])
        delta = _rotate_xy(goal - pos, math.radians(DETOURS_DEG[self._detour]))
        return displacement_to_action(delta, cfg)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """The ``skytwin.methods.Policy`` interface: the action for this slot."""
        return self(env)

    def _update_detour(self, sim: Any) -> None:
        if sim.averted_total > self._averted_seen:
            self._detour = (self._detour + 1) % len(DETOURS_DEG)
            self._hold = self.hold_slots
        elif self._hold > 0:
            self._hold -= 1
        elif self._detour:
            self._detour = 0
        self._averted_seen = sim.averted_total


def run_episode(
    env: Any, policy: Any, seed: int | None = None, options: dict | None = None
) -> dict[str, Any]:
    """Fly ``policy`` (a callable env -> action, with an optional ``reset()``) to the end.

    Returns:
        The final step's info (it carries the episode metrics).
    """
    env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    while True:
        _, _, terminated, truncated, info = env.step(policy(env))
        if terminated or truncated:
            return info
