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
random actions (``skytwin.learning.learner.Learner``). Its measured times and crashes are
in results/REPORT.md (issue 21, session 7).

:class:`SafeGlidePolicy` (``scripted-ego-glide-safe``, ours) is the same glide with the
two faults measured on the held-out cities mended, using the twin as the DT-assisted
methods do:

- **Climbing blind.** The glide climbs out at 45 degrees from 60 m (or from the start's
  20 m), where the sensed disk is 35 m (12 m) wide, into buildings not yet seen. Here a
  move that the strict view (unknown cells are buildings up to the area's height) would
  avert, made below the ceiling, is replaced by a straight climb: a building is a prism
  standing on the ground, so the column above a free point is free.
- **Stalling behind a building above the ceiling.** Flown straight at the target, the
  substitution bounces off such a building until the episode ends. Here, when the
  straight line to the target at the ceiling meets a known building that reaches it,
  the UAV heads for the first corner of the shortest way around the known buildings
  (:class:`~skytwin.planning.route.AltitudePlan` at the ceiling, the planners' own path
  search).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from skytwin.env.frame import absolute_action, target_bearing_rad
from skytwin.planning.guard import Guard
from skytwin.planning.paths import merge_cells, rects_at_altitude, segments_hit_rects
from skytwin.planning.route import AltitudePlan
from skytwin.world.kinematics import displacement_to_action, slot_displacement_m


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


DETOUR_MARGIN_M = 1.0
"""Distance kept beyond the clearance by the detour's path search [m] (the planners')."""


def _tall_boxes(height_m: np.ndarray, floor_m: float, area: Any):
    """The boxes of the cells at least ``floor_m`` tall.

    Merged on the bounding window of those cells only: the whole map's merge is a Python
    loop over every row, which each slot would pay.
    """
    tall = height_m >= floor_m
    if not tall.any():
        return np.zeros((0, 3)), np.zeros((0, 3))
    ii, jj = np.nonzero(tall)
    i0, i1, j0, j1 = ii.min(), ii.max() + 1, jj.min(), jj.max() + 1
    window = np.where(tall, height_m, 0.0)[i0:i1, j0:j1]
    origin = (i0 * area.cell_x_m, j0 * area.cell_y_m)
    return merge_cells(window, area.cell_x_m, area.cell_y_m, origin)


def detour_point_m(sim: Any, user_m: np.ndarray, cfg: Any) -> np.ndarray:
    """Where to head for ``user_m``: itself, or the first corner around the known buildings.

    The corner is the first waypoint of the shortest path at the ceiling among the twin's
    known buildings that reach it; the user itself when the straight line is clear or no
    path is found.
    """
    pos = np.asarray(sim.position_m, dtype=float)
    user = np.asarray(user_m, dtype=float)
    grow_m = cfg.uav.clearance_m + DETOUR_MARGIN_M
    boxes = _tall_boxes(sim.known_height_m, cfg.uav.z_max_m - grow_m, cfg.area)
    rects = rects_at_altitude(*boxes, cfg.uav.z_max_m, grow_m)
    if len(rects) == 0 or not segments_hit_rects(pos[:2], user[:2], rects)[0]:
        return user
    path = AltitudePlan(cfg, boxes, cfg.uav.z_max_m, DETOUR_MARGIN_M).graph.path(pos, user)
    if not path or len(path) < 2:
        return user
    return np.array([path[0][0], path[0][1], user[2]])


def _wrap_rad(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


class SafeGlidePolicy(GlidePolicy):
    """The glide rule that climbs only where the twin has seen and detours (module doc)."""

    def reset(self, env: Any) -> None:
        """Build the strict-view guard for the env's configuration."""
        self.guard = Guard(env.unwrapped.sim.cfg, "strict")

    def act(self, obs: np.ndarray, env: Any = None) -> np.ndarray:
        """The glide action at the detour point, or a straight climb where it is blind."""
        sim = env.unwrapped.sim
        k = sim.target_user()
        if k < 0:
            return np.array([1.0, -1.0, 0.0])
        cfg, pos = sim.cfg, np.asarray(sim.position_m, dtype=float)
        user = np.asarray(sim.scene.users_m[k], dtype=float)
        aim = detour_point_m(sim, user, cfg)
        action = glide_action(self.rule, pos, aim, cfg)
        bearing = target_bearing_rad(sim)
        action[2] = _wrap_rad(math.atan2(aim[1] - pos[1], aim[0] - pos[0]) - bearing) / math.pi
        return self._climb_if_blind(sim, action, bearing, cfg)

    def _climb_if_blind(self, sim: Any, action: np.ndarray, bearing: float, cfg: Any):
        """``action``, or a straight climb when the strict view averts it below the ceiling."""
        pos = np.asarray(sim.position_m, dtype=float)
        room_m = cfg.uav.z_max_m - pos[2]
        env_action = absolute_action(action, bearing)
        end = pos + slot_displacement_m(env_action, cfg.uav.v_max_mps, cfg.slot.slot_s)
        end[2] = min(end[2], cfg.uav.z_max_m)
        if room_m <= 1.0 or self.guard.is_safe(sim, pos, end):
            return action
        step_m = cfg.uav.v_max_mps * cfg.slot.slot_s
        up = displacement_to_action(np.array([0.0, 0.0, min(room_m, step_m)]),
                                    cfg.uav.v_max_mps, cfg.slot.slot_s)  # fmt: skip
        return np.array([float(up[0]), -1.0, 0.0])
