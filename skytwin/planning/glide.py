"""A glide rule: descend toward the target GU over its last metres, climb out after.

Where a GU needs many slots of data (the ``heavy`` suites) the rate decides the mission
time, and the rate rises as the UAV comes down (the slots a GU needs at 120 m are about
2.5 x those at 20 m, ``skytwin.planning.service.slots_needed``). The fixed rule
(``scripted-ego-link``: full speed at the target, at the ceiling) never comes down; the
oracle flies the whole mission at 14 m, which only a UAV that knows every building can
do. This rule is the simplest thing between them, in the target frame of the
``*-ego-link`` env (:mod:`skytwin.env.ego_state`):

- farther than ``glide_m`` (horizontally) from the target: full speed at it, climbing at
  ``climb_deg`` above the horizontal until the ceiling (the clamped band then flies
  level);
- within it: straight at the point ``serve_m`` above the GU, at the speed that reaches it
  in one slot when it is nearer than a slot, so the UAV comes down over the last
  ``glide_m`` metres (the cells below that path were sensed from higher up) and hovers
  there until the GU is served.

It reads only the schedule's target and the UAV's position (no map); the env's shield
and substitution keep it off the buildings the twin knows. It is a baseline
(``scripted-ego-glide``) and a teacher: the ``*-ego-near`` methods fly it, plus
exploration noise, for their first ``td3.learning_starts`` steps instead of uniform
random actions (``skytwin.learning.loop.Learner``). Its measured times and crashes are
in results/REPORT.md (issue 21, session 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class GlideRule:
    """The glide rule's three numbers (see the module docstring)."""

    glide_m: float = 60.0
    """Horizontal distance from the target at which the descent starts [m]."""
    serve_m: float = 60.0
    """Altitude over the GU the descent ends at [m]."""
    climb_deg: float = 45.0
    """Climb angle above the horizontal away from the target zone [deg]."""


def _unit(psi_ver_rad: float) -> float:
    """The action component of a vertical angle from +z (0 up, pi down)."""
    return 2.0 * psi_ver_rad / math.pi - 1.0


def glide_action(rule: GlideRule, pos_m: np.ndarray, user_m: np.ndarray, cfg: Any) -> np.ndarray:
    """The rule's target-frame action (speed, vertical angle, heading 0) at ``pos_m``.

    Args:
        rule: the rule's numbers.
        pos_m: (3,) UAV position [m].
        user_m: (3,) target GU [m].
        cfg: the configuration (``uav.v_max_mps``, ``slot``, ``uav.z_max_m``).
    """
    step_m = cfg.uav.v_max_mps * cfg.slot.slot_s
    h = float(np.hypot(*(np.asarray(user_m[:2], float) - np.asarray(pos_m[:2], float))))
    z = float(pos_m[2])
    if h > rule.glide_m:
        climbing = z < cfg.uav.z_max_m - 1.0
        psi = math.pi / 2 - math.radians(rule.climb_deg) if climbing else math.pi / 2
        return np.array([1.0, _unit(psi), 0.0])
    drop = max(z - rule.serve_m, 0.0)
    dist = math.hypot(h, drop)
    if dist < 0.5:
        return np.array([-1.0, 0.0, 0.0])  # speed 0: hover
    speed = 2.0 * min(1.0, dist / step_m) - 1.0
    return np.array([speed, _unit(math.atan2(h, -drop)), 0.0])


class GlidePolicy:
    """:func:`glide_action` as a :class:`skytwin.policy.Policy` of the ego-link env."""

    def __init__(self, rule: GlideRule = GlideRule()) -> None:
        self.rule = rule

    def reset(self, env: Any) -> None:
        """Nothing to reset: the rule is memoryless."""

    def act(self, obs: np.ndarray, env: Any = None) -> np.ndarray:
        """The action for the env's simulator state (``obs`` is not read)."""
        sim = env.unwrapped.sim
        k = sim.target_user()
        if k < 0:
            return np.array([1.0, -1.0, 0.0])
        return glide_action(self.rule, sim.position_m, sim.scene.users_m[k], sim.cfg)
