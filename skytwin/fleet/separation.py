"""Distances between UAVs moving at once, and where a fleet starts (design section 9).

Within a slot every UAV flies its straight move at constant speed over the same time,
so two UAVs are at ``p_a + t (q_a - p_a)`` and ``p_b + t (q_b - p_b)`` for t in [0, 1];
their least distance over the slot has a closed form (the relative position is linear
in t). The shield keeps it at least the separation; closer than the crash distance is
a collision.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from skytwin.config import Config

Point = Sequence[float]


def min_distance_m(p_a: Point, q_a: Point, p_b: Point, q_b: Point) -> float:
    """Least distance over a slot between UAV a (p_a -> q_a) and b (p_b -> q_b) [m]."""
    r0 = [pa - pb for pa, pb in zip(p_a, p_b, strict=True)]
    d = [(qa - pa) - (qb - pb) for pa, qa, pb, qb in zip(p_a, q_a, p_b, q_b, strict=True)]
    dd = sum(v * v for v in d)
    along = sum(a * b for a, b in zip(r0, d, strict=True))
    t = 0.0 if dd == 0.0 else min(max(-along / dd, 0.0), 1.0)
    return math.sqrt(sum((a + t * b) ** 2 for a, b in zip(r0, d, strict=True)))


def separation_m(cfg: Config) -> float:
    """The separation the shield keeps: ``fleet.separation_m``, else 2 x the clearance."""
    sep = cfg.fleet.separation_m
    return 2.0 * cfg.uav.clearance_m if sep is None else float(sep)


def start_positions_m(cfg: Config) -> np.ndarray:
    """(N, 3) starts: UAV k at ``uav.start_m + (k * fleet.start_spacing_m, 0, 0)``.

    UAV 0 starts where the single UAV does. The generator keeps every footprint at
    least ``city.start_clearance_m`` (60 m) from ``uav.start_m``, so with the default
    spacing (12 m) four UAVs start at least 24 m from any generated building.
    """
    n = cfg.fleet.n_uavs
    start = np.asarray(cfg.uav.start_m, dtype=float)
    return start + np.outer(np.arange(n) * cfg.fleet.start_spacing_m, [1.0, 0.0, 0.0])


def move_violates(p: Point, q: Point, others: Sequence[tuple[Point, Point]], sep_m: float) -> bool:
    """True when move p -> q comes closer than ``sep_m`` to another UAV's move.

    A UAV already closer than ``sep_m`` to another (possible only without the fleet
    veto) may still move, as long as it does not come closer to it than it is.
    """
    for p_b, q_b in others:
        need = min(sep_m, math.dist(p, p_b) - 1e-9)
        if min_distance_m(p, q, p_b, q_b) < need:
            return True
    return False
