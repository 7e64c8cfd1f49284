"""The planners' own safety check: shorten a step the shield would avert.

The check is the shield's (``skytwin.twin.shield.Shield``) on the simulator's twin map,
with the clearance widened by ``GUARD_MARGIN_M`` so that rounding (float32 actions)
never puts a move on the boundary. The twin planner always checks in ``strict`` view
(it never flies through a cell it has not sensed, so it cannot crash); the oracle checks
in the env's own mode (its plans already avoid every true building).
"""

from __future__ import annotations

import numpy as np

from skytwin.config import Config
from skytwin.twin.footprint import grid_of
from skytwin.twin.shield import Shield
from skytwin.world.kinematics import displacement_to_action, slot_displacement_m

GUARD_MARGIN_M = 0.5
"""Extra clearance of the guard beyond the shield's [m]."""

FRACTIONS = (1.0, 0.75, 0.5, 0.3, 0.15, 0.05)
"""Fractions of the wanted step tried, longest first."""


class Guard:
    """Finds the longest safe prefix of a wanted move.

    Args:
        cfg: the configuration.
        mode: the shield view to check in (``twin``, ``snapshot`` or ``strict``).
    """

    def __init__(self, cfg: Config, mode: str) -> None:
        wide = cfg.override({"uav.clearance_m": cfg.uav.clearance_m + GUARD_MARGIN_M})
        self.cfg = cfg
        self.shield = Shield(wide, grid_of(cfg.area), mode)

    def action(self, sim, target_m: np.ndarray) -> np.ndarray:
        """Action towards ``target_m`` (3,) [m], shortened until the move is safe.

        Args:
            sim: the simulator (``position_m``, ``known``, ``known_height_m``, ``snapshot``).
            target_m: wanted end of the slot [m].

        Returns:
            (3,) float32 action: the longest safe fraction of the wanted move, else a
            safe climb (sensing from higher up reveals more), else hover.
        """
        cfg = self.cfg
        p = np.asarray(sim.position_m, dtype=float)
        want = np.asarray(target_m, dtype=float) - p
        if not np.any(want):
            return displacement_to_action(want, cfg.uav.v_max_mps, cfg.slot.slot_s)
        climb = max(0.0, cfg.uav.z_max_m - GUARD_MARGIN_M - p[2])
        step = cfg.uav.v_max_mps * cfg.slot.slot_s
        tries = [want * f for f in FRACTIONS]
        tries += [np.array([0.0, 0.0, min(climb, step * f)]) for f in (1.0, 0.5) if climb > 0]
        for delta in tries:
            act = displacement_to_action(delta, cfg.uav.v_max_mps, cfg.slot.slot_s)
            q = p + slot_displacement_m(act, cfg.uav.v_max_mps, cfg.slot.slot_s)
            if not self.shield.averted(tuple(p), tuple(q), sim):
                return act
        return displacement_to_action(np.zeros(3), cfg.uav.v_max_mps, cfg.slot.slot_s)

    def is_safe(self, sim, start_m: np.ndarray, end_m: np.ndarray) -> bool:
        """True when the move start -> end passes the guard."""
        return not self.shield.averted(tuple(start_m), tuple(end_m), sim)

    def escape(self, sim) -> np.ndarray:
        """A full safe step in one of 16 horizontal headings or straight down (stuck UAV).

        Returns the first heading (in a fixed order) the guard accepts, else hover.
        """
        cfg = self.cfg
        step = cfg.uav.v_max_mps * cfg.slot.slot_s
        p = np.asarray(sim.position_m, dtype=float)
        down = max(0.0, p[2] - cfg.uav.z_min_m - GUARD_MARGIN_M)
        heads = [np.array([np.cos(a), np.sin(a), 0.0]) for a in np.arange(16) * np.pi / 8]
        for delta in [h * step * f for f in (1.0, 0.5) for h in heads] + [
            np.array([0.0, 0.0, -min(down, step)])
        ]:
            act = displacement_to_action(delta, cfg.uav.v_max_mps, cfg.slot.slot_s)
            q = p + slot_displacement_m(act, cfg.uav.v_max_mps, cfg.slot.slot_s)
            if np.any(delta) and not self.shield.averted(tuple(p), tuple(q), sim):
                return act
        return displacement_to_action(np.zeros(3), cfg.uav.v_max_mps, cfg.slot.slot_s)
