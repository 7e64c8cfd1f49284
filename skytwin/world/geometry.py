"""Exact segment-versus-box geometry (slab method), vectorised over segments and boxes.

Boxes are closed and axis-aligned: a segment that touches a face, an edge or a corner
hits the box. A clearance margin ``c`` grows each box by ``c`` along every axis, so
"within the clearance" means an L-infinity (Chebyshev) distance of at most ``c``: a
conservative superset of the Euclidean margin, exact for the slab test. This is our
reading of "passes within the 5 m clearance" (docs/design.md section 2).
"""

from __future__ import annotations

import numpy as np


def segments_hit_boxes(
    start_m: np.ndarray,
    end_m: np.ndarray,
    box_min_m: np.ndarray,
    box_max_m: np.ndarray,
    clearance_m: float = 0.0,
) -> np.ndarray:
    """Which segments pass within ``clearance_m`` of which boxes.

    Args:
        start_m: (S, 3) or (3,) segment start points [m].
        end_m: (S, 3) or (3,) segment end points [m]; equal to start for a point.
        box_min_m: (B, 3) lower corners [m].
        box_max_m: (B, 3) upper corners [m].
        clearance_m: margin added to every side of every box [m].

    Returns:
        (S, B) bool, True where segment s comes within the clearance of box b.
    """
    p0 = np.asarray(start_m, dtype=float).reshape(-1, 3)
    d = np.asarray(end_m, dtype=float).reshape(-1, 3) - p0
    lo = np.asarray(box_min_m, dtype=float).reshape(-1, 3) - clearance_m
    hi = np.asarray(box_max_m, dtype=float).reshape(-1, 3) + clearance_m
    rel_lo = lo[None, :, :] - p0[:, None, :]  # (S, B, 3)
    rel_hi = hi[None, :, :] - p0[:, None, :]
    dd = d[:, None, :]
    parallel = dd == 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t1, t2 = rel_lo / dd, rel_hi / dd
    inside = (rel_lo <= 0.0) & (rel_hi >= 0.0)  # start inside the slab (parallel axes)
    t_near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter = np.maximum(t_near.max(axis=2), 0.0)
    leave = np.minimum(t_far.min(axis=2), 1.0)
    return enter <= leave


def segment_hits_any(
    start_m: np.ndarray,
    end_m: np.ndarray,
    box_min_m: np.ndarray,
    box_max_m: np.ndarray,
    clearance_m: float = 0.0,
) -> bool:
    """True when the single segment start->end comes within the clearance of any box."""
    if len(box_min_m) == 0:
        return False
    return bool(segments_hit_boxes(start_m, end_m, box_min_m, box_max_m, clearance_m).any())


def line_of_sight(
    uav_m: np.ndarray, users_m: np.ndarray, box_min_m: np.ndarray, box_max_m: np.ndarray
) -> np.ndarray:
    """LoS for K users at once: (K,) bool, True where segment UAV->GU meets no box."""
    users = np.asarray(users_m, dtype=float).reshape(-1, 3)
    if len(box_min_m) == 0:
        return np.ones(len(users), dtype=bool)
    start = np.broadcast_to(np.asarray(uav_m, dtype=float), users.shape)
    return ~segments_hit_boxes(start, users, box_min_m, box_max_m).any(axis=1)
