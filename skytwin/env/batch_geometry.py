"""The batched slot's geometry as compiled (numba) kernels, one mission's numbers each.

What: the proposed move, the flight-box clamp and the area test, the segment-box crash
test over a mission's padded boxes and the shield's check on the twin's known heights
(``hits_known``: the ``twin``, ``snapshot`` and ``strict`` modes), in scalar form so the
batch loops of ``batch_world`` and ``batch_substitute`` call them per mission. Why apart:
they are the same tests as the single simulator's (``skytwin.world.kinematics``,
``skytwin.twin.shield``), kept side by side here so a change to one is read beside the
other.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skytwin.twin.shield import ESCAPE_TOL_M, SHIELD_MODES, _window_max_height

SNAPSHOT = SHIELD_MODES.index("snapshot")
STRICT = SHIELD_MODES.index("strict")


@njit(cache=True)
def propose(px, py, pz, a0, a1, a2, v_max, slot_s):  # pragma: no cover - compiled
    """``skytwin.world.kinematics.move_floats``: the end point and the commanded speed."""
    u0 = (min(max(a0, -1.0), 1.0) + 1.0) / 2.0
    u1 = (min(max(a1, -1.0), 1.0) + 1.0) / 2.0
    u2 = (min(max(a2, -1.0), 1.0) + 1.0) / 2.0
    speed = u0 * v_max
    psi_ver, psi_hor = u1 * math.pi, u2 * 2.0 * math.pi
    s = speed * slot_s
    horizontal = s * math.sin(psi_ver)
    qx = px + horizontal * math.cos(psi_hor)
    qy = py + horizontal * math.sin(psi_hor)
    return qx, qy, pz + s * math.cos(psi_ver), speed


@njit(cache=True)
def dist3(ax, ay, az, bx, by, bz):  # pragma: no cover - compiled
    """Euclidean distance of two points [m]."""
    dx, dy, dz = ax - bx, ay - by, az - bz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def clamp_into_box(px, py, pz, qx, qy, qz, a2, prm):  # pragma: no cover - compiled
    """``skytwin.world.kinematics.clamp_into_box`` for heading action ``a2``: (q, clamped)."""
    sx, sy, z_lo, z_hi = prm[3], prm[4], prm[5], prm[6]
    if 0.0 <= qx <= sx and 0.0 <= qy <= sy and z_lo <= qz <= z_hi:
        return qx, qy, qz, False
    x, y, z = qx, qy, qz
    if not z_lo <= qz <= z_hi:
        psi = (min(max(a2, -1.0), 1.0) + 1.0) * math.pi
        dz = min(max(qz, z_lo), z_hi) - pz
        s_m = dist3(px, py, pz, qx, qy, qz)
        horizontal = math.sqrt(max(s_m * s_m - dz * dz, 0.0))
        x = px + horizontal * math.cos(psi)
        y = py + horizontal * math.sin(psi)
        z = pz + dz
    return min(max(x, 0.0), sx), min(max(y, 0.0), sy), z, True


@njit(cache=True, inline="always")
def end_point(px, py, pz, a0, a1, a2, prm):  # pragma: no cover - compiled
    """Where the env moves the UAV for an action before its shield: (q, speed, clamped)."""
    qx, qy, qz, speed = propose(px, py, pz, a0, a1, a2, prm[0], prm[1])
    clamped = False
    if prm[13] > 0.0:
        qx, qy, qz, clamped = clamp_into_box(px, py, pz, qx, qy, qz, a2, prm)
    return qx, qy, qz, speed, clamped


@njit(cache=True, inline="always")
def leaves_area(qx, qy, qz, prm):  # pragma: no cover - compiled
    """``Shield.leaves_area``: q outside [0, size_x] x [0, size_y] x [z_min, z_max]."""
    return not (0.0 <= qx <= prm[3] and 0.0 <= qy <= prm[4] and prm[5] <= qz <= prm[6])


@njit(cache=True)
def _axis_times(p, d, lo, hi):  # pragma: no cover - compiled
    """One axis of the slab test: (t_near, t_far) as ``segments_hit_boxes`` computes them."""
    rel_lo, rel_hi = lo - p, hi - p
    if d == 0.0:
        if rel_lo <= 0.0 and rel_hi >= 0.0:
            return -np.inf, np.inf
        return np.inf, -np.inf
    t1, t2 = rel_lo / d, rel_hi / d
    return min(t1, t2), max(t1, t2)


@njit(cache=True)
def segment_hits_box(px, py, pz, qx, qy, qz, x0, y0, z0, x1, y1, z1, c):  # pragma: no cover
    """``skytwin.world.geometry.segments_hit_boxes`` for one segment and one box."""
    nx, fx = _axis_times(px, qx - px, x0 - c, x1 + c)
    ny, fy = _axis_times(py, qy - py, y0 - c, y1 + c)
    nz, fz = _axis_times(pz, qz - pz, z0 - c, z1 + c)
    enter = max(max(max(nx, ny), nz), 0.0)
    leave = min(min(min(fx, fy), fz), 1.0)
    return enter <= leave


@njit(cache=True, inline="always")
def _boxes_hit(px, py, pz, qx, qy, qz, bmin, bmax, nb, c):  # pragma: no cover - compiled
    """``BoxIndex.segment_hits``: the bounding-box prefilter, then the exact slab test."""
    lx, ly, lz = min(px, qx), min(py, qy), min(pz, qz)
    hx, hy, hz = max(px, qx), max(py, qy), max(pz, qz)
    for b in range(nb):
        x0, y0, z0 = bmin[b, 0] - c, bmin[b, 1] - c, bmin[b, 2] - c
        x1, y1, z1 = bmax[b, 0] + c, bmax[b, 1] + c, bmax[b, 2] + c
        meets = x0 <= hx and lx <= x1 and y0 <= hy and ly <= y1 and z0 <= hz and lz <= z1
        if meets and segment_hits_box(
            px, py, pz, qx, qy, qz, bmin[b, 0], bmin[b, 1], bmin[b, 2],
            bmax[b, 0], bmax[b, 1], bmax[b, 2], c,
        ):  # fmt: skip
            return True
    return False


@njit(cache=True)
def _believed(h, known, snap, mode, unknown_h):  # pragma: no cover - compiled
    """``Shield.window_heights_m`` of one cell (its height, known and snapshot flags)."""
    if mode == 1:
        return h if snap else 0.0
    if mode == 2 and not known:
        return unknown_h
    return h


@njit(cache=True)
def _linf_gap(px, py, pz, x0, y0, x1, y1, h):  # pragma: no cover - compiled
    """``linf_gap_m`` of a point to the box [x0, x1] x [y0, y1] x [0, h]."""
    return max(max(max(x0 - px, px - x1), max(y0 - py, py - y1)), max(0.0 - pz, pz - h))


@njit(cache=True)
def _tall(h, floor_m):  # pragma: no cover - compiled
    """The shield's filter: a believed box that can come within the clearance."""
    return h >= floor_m if floor_m > 0.0 else h > 0.0


@njit(cache=True)
def hits_known(
    px, py, pz, qx, qy, qz, known_h, known, snapshot, mode, ex, ey, prm, c
):  # pragma: no cover - compiled
    """``Shield.hits_known`` with clearance ``c``: the move comes within c of a believed box.

    The same rule as the shield's: the cells the UAV stands in (L-infinity gap <= 0) ask
    only that the move end outside every believed box; the nearest other box sets the
    margin (c, or the current gap less ``ESCAPE_TOL_M`` inside the clearance).
    """
    floor_m = min(pz, qz) - c
    i0, i1, j0, j1, tallest = _window_max_height(
        known_h, known, snapshot, mode, prm[7], prm[8], prm[9],
        min(px, qx) - c, max(px, qx) + c, min(py, qy) - c, max(py, qy) + c,
    )  # fmt: skip
    if tallest <= 0.0 or tallest < floor_m:
        return False
    nearest, own, ends_inside = np.inf, False, False
    for i in range(i0, i1):
        for j in range(j0, j1):
            h = _believed(known_h[i, j], known[i, j], snapshot[i, j], mode, prm[7])
            if not _tall(h, floor_m):
                continue
            gap = _linf_gap(px, py, pz, ex[i], ey[j], ex[i + 1], ey[j + 1], h)
            if gap <= 0.0:
                own = True
            else:
                nearest = min(nearest, gap)
            if _linf_gap(qx, qy, qz, ex[i], ey[j], ex[i + 1], ey[j + 1], h) <= 0.0:
                ends_inside = True
    if own and ends_inside:
        return True
    if nearest == np.inf:
        return False
    margin = c if nearest >= c else nearest - ESCAPE_TOL_M
    for i in range(i0, i1):
        for j in range(j0, j1):
            h = _believed(known_h[i, j], known[i, j], snapshot[i, j], mode, prm[7])
            if not _tall(h, floor_m):
                continue
            if _linf_gap(px, py, pz, ex[i], ey[j], ex[i + 1], ey[j + 1], h) <= 0.0:
                continue  # the UAV's own cells (checked above)
            if segment_hits_box(
                px, py, pz, qx, qy, qz, ex[i], ey[j], 0.0, ex[i + 1], ey[j + 1], h, margin
            ):
                return True
    return False
