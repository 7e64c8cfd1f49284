"""Service points: where the UAV can deliver a GU's data, and in how many slots.

A service point for GU k at altitude z is a point whose horizontal distance to the GU is
at most z tan(beta_com) minus a small margin (inside the communication cone), that lies
in the area and outside the grown obstacles at z, and from which the segment to the GU
meets no building (LoS) in the planner's map (true boxes for the oracle, known boxes
for the twin planner). The slots it needs are ceil(Lambda / (min(R_bu, R_uk) delta_2))
with the mean-power rates derated by a fading margin (``fade_margin_db``; none when the
config has no fading): a planning estimate, the simulator's fading decides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skytwin.config import Config
from skytwin.planning.paths import points_in_rects
from skytwin.radio.channel import bs_uav_rate_bps, large_scale_loss_db, rate_bps
from skytwin.world.geometry import segments_hit_boxes

EDGE_MARGIN_M = 0.5
"""Service points keep this far inside the area [m]."""

CONE_MARGIN_M = 1.0
"""Service points stay this far inside the cone's horizontal radius [m]."""


@dataclass(frozen=True)
class Candidates:
    """Service points of one GU.

    Attributes:
        points_m: (C, 3) positions [m].
        slots: (C,) int slots of service each needs (>= 1).
    """

    points_m: np.ndarray
    slots: np.ndarray


def slots_needed(points_m: np.ndarray, user_m: np.ndarray, cfg: Config, fade_margin_db: float):
    """(C,) slots to deliver Lambda from each point in LoS (inf where no rate)."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    fade = 10.0 ** (-fade_margin_db / 10.0) if cfg.radio.fading else 1.0
    r_bu = bs_uav_rate_bps(pts, cfg.radio, fade)
    dist = np.linalg.norm(pts - np.asarray(user_m, dtype=float), axis=1)
    loss = large_scale_loss_db(dist, True, cfg.radio, pts[:, 2])
    r_uk = rate_bps(cfg.radio.p_uav_dbm, loss, fade, cfg.radio)
    bits = np.minimum(r_bu, r_uk) * cfg.slot.delta2_s
    with np.errstate(divide="ignore"):
        return np.ceil(cfg.mission.data_mbit * 1e6 / bits - 1e-9)


def ring_offsets_m(radius_m: float, n_angles: int, fractions) -> np.ndarray:
    """(A * F + 1, 2) horizontal offsets: n_angles on rings radius * f, plus the centre."""
    ang = 2.0 * math.pi * (np.arange(n_angles) + 0.5) / n_angles
    unit = np.column_stack((np.cos(ang), np.sin(ang)))
    rings = [radius_m * f * unit for f in fractions]
    return np.vstack([*rings, np.zeros((1, 2))])


def service_candidates(
    user_m: np.ndarray,
    altitude_m: float,
    cfg: Config,
    map_boxes: tuple[np.ndarray, np.ndarray],
    blocked_rects: np.ndarray,
    n_angles: int = 16,
    fractions=(1.0, 0.75, 0.5),
    fade_margin_db: float = 2.0,
    max_slots: int = 4,
    max_radius_m: float | None = None,
) -> Candidates:
    """Service points of one GU at one altitude (see the module docstring).

    Args:
        user_m: (3,) GU position [m].
        altitude_m: altitude of the points [m].
        cfg: the configuration.
        map_boxes: (box_min_m, box_max_m) of the planner's map, for LoS.
        blocked_rects: (R, 4) grown obstacle rectangles at this altitude [m].
        n_angles: points per ring.
        fractions: ring radii as fractions of the cone radius.
        fade_margin_db: fading margin of the slot estimate [dB].
        max_slots: points needing more slots are dropped.
        max_radius_m: cap on the horizontal offset from the GU [m] (None: the cone).

    Returns:
        The feasible points and their slot counts (possibly none).
    """
    radius = max(0.0, altitude_m * math.tan(cfg.radio.beta_com_rad) - CONE_MARGIN_M)
    if max_radius_m is not None:
        radius = max(0.0, min(radius, max_radius_m))
    xy = np.asarray(user_m[:2], dtype=float) + ring_offsets_m(radius, n_angles, fractions)
    e = EDGE_MARGIN_M
    ok = (xy[:, 0] >= e) & (xy[:, 1] >= e)
    ok &= (xy[:, 0] <= cfg.area.size_x_m - e) & (xy[:, 1] <= cfg.area.size_y_m - e)
    ok &= ~points_in_rects(xy, blocked_rects)
    pts = np.column_stack((xy[ok], np.full(int(ok.sum()), float(altitude_m))))
    if len(pts) and len(map_boxes[0]):
        ends = np.broadcast_to(np.asarray(user_m, dtype=float), pts.shape)
        pts = pts[~segments_hit_boxes(pts, ends, *map_boxes).any(axis=1)]
    slots = slots_needed(pts, np.asarray(user_m, dtype=float), cfg, fade_margin_db)
    keep = slots <= max_slots
    return Candidates(pts[keep], slots[keep].astype(int))
