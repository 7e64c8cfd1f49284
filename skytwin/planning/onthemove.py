"""Serving on the move: a candidate of the clairvoyant reference (issue 35, item 1).

The oracle's own plan hovers on a service point until its GU is served; a UAV that
keeps flying while the data flows saves those slots. This rule flies at the ceiling
(less ``ABOVE_CEILING_M``), where the communication cone is widest:

- while the target GU (the first unserved of the schedule) is outside the cone: full
  speed towards the point above it, around the buildings that reach the ceiling
  (:func:`skytwin.planning.glide.detour_point_m`, on the buildings the twin knows);
  below the ceiling straight up instead where the strict view (unknown cells are
  buildings) averts that step;
- once it is inside: full speed towards the next GU of the schedule, the step's end
  pulled back so that the target stays ``margin_m`` inside the cone (it keeps being
  served while the UAV moves on). With ``close_in_m`` > 0 that margin grows by
  ``close_in_m`` every slot the same target stays unserved inside the cone, so a UAV
  whose link at the cone's edge is weak (far, or behind a building) closes in on the
  point above the target instead of waiting at the edge.

Every move is the longest safe prefix under :class:`~skytwin.planning.guard.Guard` in the
env's shield view (or, where none is left, its escape step in another heading). It is
flown in the reference's own env (absolute actions, the paper's band) and is meant for a
twin that holds the true city (the reference's full-map candidates,
:mod:`skytwin.planning.portfolio`), though it flies on any twin.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from skytwin.planning.glide import detour_point_m
from skytwin.planning.guard import Guard

ABOVE_CEILING_M = 1.0
"""The cruise altitude is this far below ``uav.z_max_m`` [m]."""


class OnTheMovePolicy:
    """The serve-on-the-move rule (module docstring) as a policy of the reference's env.

    Args:
        margin_m: how far inside the cone the served GU is kept while moving on [m].
        close_in_m: how much that margin grows each slot the same GU stays unserved
            inside the cone [m] (0: it never grows).
    """

    name = "on-the-move"

    def __init__(self, margin_m: float = 5.0, close_in_m: float = 0.0) -> None:
        if margin_m < 0 or close_in_m < 0:
            raise ValueError(f"margin_m and close_in_m must be >= 0, got {margin_m}, {close_in_m}")
        self.margin_m = margin_m
        self.close_in_m = close_in_m
        self._serving = (-1, 0)  # (the GU served inside its cone, slots so far)

    def reset(self, env: Any) -> None:
        """Build the guard in the env's shield view, and the strict one for the climb."""
        sim = env.unwrapped.sim
        self.guard = Guard(sim.cfg, sim.shield_mode)
        self.strict = Guard(sim.cfg, "strict")
        self._serving = (-1, 0)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """The guarded action towards this slot's aim point (``obs`` is not read).

        Where the guard leaves no step towards it (grazing a building's clearance), a full
        safe step in another heading (:meth:`Guard.escape`).
        """
        sim = env.unwrapped.sim
        aim = self.aim_m(sim)
        action = self.guard.action(sim, aim)
        stuck = action[0] <= -1.0 and not np.allclose(aim, sim.position_m)
        return self.guard.escape(sim) if stuck else action

    def aim_m(self, sim: Any) -> np.ndarray:
        """Where the UAV should be at the end of this slot [m]."""
        pos = np.asarray(sim.position_m, dtype=float)
        k = sim.target_user()
        if k < 0:
            return pos
        cfg = sim.cfg
        users = np.asarray(sim.scene.users_m, dtype=float)
        cruise = cfg.uav.z_max_m - ABOVE_CEILING_M
        if math.dist(pos, users[k]) > pos[2] / math.cos(cfg.radio.beta_com_rad):
            goal = detour_point_m(sim, users[k], cfg)
            aim = self._toward(pos, np.array([goal[0], goal[1], cruise]), cfg)
            return self._climb_if_blind(sim, pos, aim, cruise, cfg)
        slots = self._serving[1] + 1 if self._serving[0] == k else 0
        self._serving = (k, slots)
        margin_m = self.margin_m + self.close_in_m * slots
        rest = [j for j in sim.schedule if not sim.served[j] and j != k]
        if not rest:
            if self.close_in_m == 0:
                return pos
            rest = [k]  # the last GU: close in on the point above it
        nxt = users[rest[0]]
        aim = self._toward(pos, np.array([nxt[0], nxt[1], cruise]), cfg)
        return self._inside_cone(aim, users[k], cfg, margin_m)

    def _climb_if_blind(self, sim: Any, pos, aim, cruise: float, cfg: Any) -> np.ndarray:
        """``aim``, or straight up below the cruise altitude where the strict view averts it.

        A building is a prism on the ground, so the column above a free point is free.
        """
        if pos[2] >= cruise - ABOVE_CEILING_M or self.strict.is_safe(sim, pos, aim):
            return aim
        return self._toward(pos, np.array([pos[0], pos[1], cruise]), cfg)

    @staticmethod
    def _toward(pos: np.ndarray, goal: np.ndarray, cfg: Any) -> np.ndarray:
        """One slot's full-speed step from ``pos`` towards ``goal`` (``goal`` if nearer)."""
        step_m = cfg.uav.v_max_mps * cfg.slot.slot_s
        d = goal - pos
        n = float(np.linalg.norm(d))
        return pos + d * min(1.0, step_m / n) if n > 0 else pos

    @staticmethod
    def _inside_cone(aim: np.ndarray, user: np.ndarray, cfg: Any, margin_m: float) -> np.ndarray:
        """``aim`` moved horizontally towards ``user`` until it lies ``margin_m`` in its cone."""
        reach = aim[2] / math.cos(cfg.radio.beta_com_rad) - margin_m
        r_h = math.sqrt(max(reach * reach - (aim[2] - user[2]) ** 2, 0.0))
        h = aim[:2] - user[:2]
        n = float(np.linalg.norm(h))
        if n > r_h:
            aim = aim.copy()
            aim[:2] = user[:2] + h * (r_h / n)
        return aim
