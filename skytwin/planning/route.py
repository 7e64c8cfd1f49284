"""Routes: service points and collision-free legs at a cruise altitude, scored in slots.

A leg from point a to point b flies vertically from a to the cruise altitude z, along
the exact 2-D shortest path among the obstacles at z (``VisibilityGraph``), then
vertically to b (both vertical parts vanish when a and b are at z). The leg from the UAV
start may instead be one straight 3-D segment when that segment keeps the clearance
from every box of the map (the start lies below the cruise altitude, where more
buildings are obstacles, so this is checked in 3-D).

Slots (the slot model: at most L = v_max delta_s per slot, one GU served per slot, the
last step of a leg may be shorter): a leg of length l ending at a point that needs n
slots of service costs max(1, ceil(l / L)) + n - 1 slots. Costs carry a tie-break of
``TIE_BREAK`` per slot length flown, so that among equal slot counts the shorter wins.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skytwin.config import Config
from skytwin.planning.paths import VisibilityGraph, rects_at_altitude
from skytwin.planning.service import Candidates
from skytwin.world.geometry import segments_hit_boxes

TIE_BREAK = 1e-3
"""Cost per slot-length flown added to the slot count (never outweighs one slot)."""

EDGE_MARGIN_M = 0.5
"""Points keep this far inside the area and the altitude band [m]."""


def slot_cost(length_m: np.ndarray, service_slots: np.ndarray, step_m: float) -> np.ndarray:
    """Slots of a leg: max(1, ceil(l / L)) + n - 1, plus the length tie-break."""
    lengths = np.asarray(length_m, dtype=float)
    with np.errstate(invalid="ignore"):
        fly = np.maximum(1.0, np.ceil(lengths / step_m - 1e-6))
    return fly + np.asarray(service_slots) - 1 + TIE_BREAK * lengths / step_m


class AltitudePlan:
    """Obstacles and shortest legs at one cruise altitude.

    Args:
        cfg: the configuration.
        boxes: (box_min_m, box_max_m) of the planner's map (cells of the height map).
        altitude_m: cruise altitude z [m].
        margin_m: extra distance kept beyond the clearance [m].
    """

    def __init__(self, cfg: Config, boxes, altitude_m: float, margin_m: float) -> None:
        self.cfg = cfg
        self.z = float(altitude_m)
        self.boxes = boxes
        self.grow_m = cfg.uav.clearance_m + margin_m
        rects = rects_at_altitude(*boxes, self.z, self.grow_m)
        size = (cfg.area.size_x_m - EDGE_MARGIN_M, cfg.area.size_y_m - EDGE_MARGIN_M)
        self.graph = VisibilityGraph(rects, self.grow_m, size)
        self.blocked_rects = self.graph.rects
        self.step_m = cfg.uav.v_max_mps * cfg.slot.slot_s

    def chord_ok(self, p: np.ndarray, q: np.ndarray) -> bool:
        """True when the straight move p -> q keeps clearance + margin / 2 from the map."""
        if len(self.boxes[0]) == 0:
            return True
        pad = self.cfg.uav.clearance_m + 0.5 * (self.grow_m - self.cfg.uav.clearance_m)
        return not segments_hit_boxes(p, q, *self.boxes, pad).any()

    def leg_lengths_m(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(A, B) leg lengths [m]: vertical to z, 2-D shortest path, vertical to b."""
        a, b = np.asarray(a, dtype=float).reshape(-1, 3), np.asarray(b, dtype=float).reshape(-1, 3)
        flat = self.graph.distances(a[:, :2], b[:, :2])
        return np.abs(a[:, 2:3] - self.z) + flat + np.abs(b[:, 2] - self.z)[None, :]

    def start_lengths_m(self, start_m: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(B,) leg lengths [m] from the start: straight in 3-D where safe, else a leg."""
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        start = np.asarray(start_m, dtype=float)
        leg = self.leg_lengths_m(start, b)[0]
        if len(b) == 0:
            return leg
        hit = np.zeros(len(b), dtype=bool)
        if len(self.boxes[0]):
            lo, hi = self.boxes
            hit = segments_hit_boxes(np.tile(start, (len(b), 1)), b, lo, hi, self.grow_m).any(1)
        straight = np.where(hit, np.inf, np.linalg.norm(b - start, axis=1))
        return np.minimum(leg, straight)

    def waypoints(self, a: np.ndarray, b: np.ndarray, straight: bool = False):
        """(3,) waypoints after a up to b [m], None if unreachable.

        With ``straight``, one straight 3-D segment a -> b is used where it is safe and
        shorter than the leg (the start leg, or a re-route from off the cruise altitude).
        """
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if straight and self.start_lengths_m(a, b)[0] < self.leg_lengths_m(a, b)[0, 0] - 1e-9:
            return [b]
        flat = self.graph.path(a[:2], b[:2])
        if flat is None:
            return None
        out = [] if abs(a[2] - self.z) < 1e-9 else [np.array([a[0], a[1], self.z])]
        out += [np.array([p[0], p[1], self.z]) for p in flat]
        if abs(b[2] - self.z) >= 1e-9:
            out.append(b.copy())
        return out


@dataclass
class Visit:
    """One GU's service in a route.

    Attributes:
        user: GU index.
        point_m: (3,) service point [m].
        slots: planned slots of service there.
        waypoints_m: the leg's waypoints from the previous point, ending at ``point_m``.
    """

    user: int
    point_m: np.ndarray
    slots: int
    waypoints_m: list = field(default_factory=list)


@dataclass
class Route:
    """A planned mission: the cruise plan, the visits in order, the planned slots."""

    plan: AltitudePlan
    visits: list
    planned_slots: float


def chain_costs(plan: AltitudePlan, start_m, stages: list[Candidates]):
    """Slot costs along a fixed order: (C_0,) from the start, then stage-to-stage matrices."""
    step = plan.step_m
    first = slot_cost(plan.start_lengths_m(start_m, stages[0].points_m), stages[0].slots, step)
    pairs = [
        slot_cost(plan.leg_lengths_m(a.points_m, b.points_m), b.slots[None, :], step)
        for a, b in zip(stages[:-1], stages[1:], strict=True)
    ]
    return first, pairs


def cruise_altitudes_m(cfg: Config, wanted) -> list[float]:
    """The wanted cruise altitudes clipped into [z_min, z_max] (minus the edge margin)."""
    lo, hi = cfg.uav.z_min_m + EDGE_MARGIN_M, cfg.uav.z_max_m - EDGE_MARGIN_M
    return sorted({float(min(hi, max(lo, z))) for z in wanted})
