"""A lower bound on the mission time that no policy can beat under the slot model.

Derivation. Let p_0 be the start and p_1, ..., p_T the UAV's positions at the ends of
slots 1..T. Whatever the policy and the shield do, |p_t - p_{t-1}| <= L = v_max * delta_s
(an averted move or a crash only shortens it to 0), and service in slot t happens at p_t,
after the move. A GU k can receive data in slot t only inside the communication cone:
horizontal distance |p_t - w_k|_xy <= z_t tan(beta_com) <= rho = z_max tan(beta_com), i.e.
inside the disk D_k of radius rho around w_k. If the mission completes at slot t_f:

1. Service floor. One GU is served per slot (TDMA), and GU k needs at least n_k slots,
   so t_f >= sum_k n_k. With fading the per-slot data is unbounded (Rician and Rayleigh
   powers have unbounded support), so n_k = 1; without fading, the most a slot can carry
   is R_uk at the least possible distance z_min in LoS (min(R_bu, R_uk) <= R_uk), so
   n_k = ceil(Lambda / (R_uk(z_min) delta_2)).
2. Path floor. Sort the GUs by the slot in which they are first served; the polyline
   p_0 p_1 ... p_tf visits D_sigma(1), ..., D_sigma(K) in that order, and its horizontal
   length is at most t_f L. Walking along it, let q_j be the first point at or after
   q_{j-1} that lies in D_sigma(j): either q_j is on the circle dD_sigma(j) (the path
   entered the disk) or q_j = q_{j-1} (q_{j-1} already lay in the disk). The polyline
   p_0 q_1 ... q_K is no longer than the path, so t_f L >= P*, the least length of such a
   touch sequence over all orders. We bound P* from below without rounding error: cut
   each circle into M equal arcs; every arc lies within its sagitta
   s = rho (1 - cos(pi / M)) of its chord, so two points on arcs a and b are at least
   g(a, b) = max(0, dist(chord_a, chord_b) - 2 s) apart, and an arc can hold a point of
   D_j only if its chord comes within rho + s of w_j. Held-Karp dynamic programming over
   (visited set, arc of the current touch point), with moves costing g and free visits
   of disks that the current arc may lie in, is a relaxation of the touch sequences
   (every true sequence maps to an arc sequence that costs no more), so its optimum
   P_lb <= P*. Hence t_f >= ceil(P_lb / L).

How loose: a relaxed sequence may arrive at one end of an arc and leave from the other,
so P_lb can fall short of P* by up to one arc length 2 pi rho / M per GU (about 23 m at
K = 10, where the work budget allows M = 38): up to about 5 slots at K = 10, the main
reason the oracle is 11-26 % above the bound on 10-GU empty cities and within 6 % on
2-3-GU ones (measured in the issue-7 note).

The bound is T_lb = delta_s * max(sum_k n_k, ceil(P_lb / L)). It ignores buildings,
LoS, the climb from the start altitude and the rate needed in one slot, so it is
optimistic (loose) in a city, and tight up to the sampling term in an empty city where the
whole cone serves a GU in one slot. For K above ``MAX_EXACT_USERS`` the path floor falls
back to the farthest single disk, max_k (|p_0 - w_k|_xy - rho) / L.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.config import Config
from skytwin.radio.channel import large_scale_loss_db, rate_bps
from skytwin.world.scene import Scene

MAX_EXACT_USERS = 14
"""Largest K for the Held-Karp path floor (2^K states)."""

WORK_BUDGET = 1.5e8
"""Rough number of min-plus operations the path floor may spend; sets M."""


def samples_per_circle(n_users: int, budget: float = WORK_BUDGET) -> int:
    """Arcs per circle M so that 2^K K^2 M^2 stays near the budget (between 8 and 160)."""
    m = math.sqrt(budget / (2.0**n_users * max(1, n_users) ** 2))
    return int(min(160, max(8, m)))


def service_floor_slots(cfg: Config) -> int:
    """Least number of slots any GU needs (1 with fading; see the module docstring)."""
    if cfg.radio.fading:
        return 1
    if cfg.radio.model == "raytraced":
        return 1  # a ray-traced gain has no least loss in closed form: one slot at least
    # the least loss of any position: directly above the GU at the lowest altitude (every
    # model's LoS loss grows with the distance and, at distance = height, with the height)
    loss = large_scale_loss_db(cfg.uav.z_min_m, True, cfg.radio, cfg.uav.z_min_m)
    best_bit = float(rate_bps(cfg.radio.p_uav_dbm, loss, 1.0, cfg.radio)) * cfg.slot.delta2_s
    return max(1, math.ceil(cfg.mission.data_mbit * 1e6 / best_bit - 1e-12))


def touch_path_floor_m(
    start_xy_m: np.ndarray, users_xy_m: np.ndarray, radius_m: float, samples: int
) -> float:
    """Lower bound [m] on the shortest path from the start that touches every disk.

    Args:
        start_xy_m: (2,) start [m].
        users_xy_m: (K, 2) disk centres [m].
        radius_m: disk radius rho [m].
        samples: arcs per circle M.

    Returns:
        The Held-Karp optimum over arc sequences (module docstring, point 2).
    """
    users = np.asarray(users_xy_m, dtype=float).reshape(-1, 2)
    k = len(users)
    if k == 0:
        return 0.0
    sagitta = radius_m * (1.0 - math.cos(math.pi / samples))
    a, b = _arc_chords(np.asarray(start_xy_m, dtype=float), users, radius_m, samples)
    to_centre = _point_segment_m(users[:, None, :], a[None], b[None])  # (K, P)
    inside = to_centre <= radius_m + sagitta
    gap = _segment_segment_m(a[:, None], b[:, None], a[None], b[None]) - 2.0 * sagitta
    return _held_karp_touch(np.maximum(gap, 0.0).astype(np.float32), inside, k, samples)


def _arc_chords(start: np.ndarray, users: np.ndarray, radius_m: float, samples: int):
    """Chord end points (K M + 1, 2) twice: M arcs per circle, disk by disk, then the start."""
    ang = 2.0 * math.pi * np.arange(samples + 1) / samples
    ring = radius_m * np.column_stack((np.cos(ang), np.sin(ang)))
    pts = users[:, None, :] + ring[None, :, :]  # (K, M + 1, 2)
    a = np.vstack((pts[:, :-1].reshape(-1, 2), start[None]))
    b = np.vstack((pts[:, 1:].reshape(-1, 2), start[None]))
    return a, b


def _point_segment_m(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from points p to segments a-b (broadcast, last axis 2)."""
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / den, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _segment_segment_m(a, b, c, d) -> np.ndarray:
    """Distance [m] between 2-D segments a-b and c-d (broadcast): 0 if they cross."""
    ends = np.minimum(
        np.minimum(_point_segment_m(a, c, d), _point_segment_m(b, c, d)),
        np.minimum(_point_segment_m(c, a, b), _point_segment_m(d, a, b)),
    )

    def cross(o, p, q):
        return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (p[..., 1] - o[..., 1]) * (
            q[..., 0] - o[..., 0]
        )

    d1, d2 = cross(c, d, a), cross(c, d, b)
    d3, d4 = cross(a, b, c), cross(a, b, d)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    return np.where(crossing, 0.0, ends)


def _held_karp_touch(dist: np.ndarray, inside: np.ndarray, k: int, m: int) -> float:
    """Min over orders of the touch-sequence length on the sampled points (float)."""
    n_pts = k * m + 1
    dp = np.full((1 << k, n_pts), np.inf, dtype=np.float32)
    dp[0, -1] = 0.0
    masks = np.arange(1 << k)
    popcount = np.array([bin(s).count("1") for s in masks])
    for size in range(k):
        layer = masks[popcount == size]
        for j in range(k):
            src = layer[(layer >> j) & 1 == 0]
            if len(src) == 0:
                continue
            _relax(dp, src, src | (1 << j), dist[:, j * m : (j + 1) * m], inside[j], j * m, m)
    return float(dp[-1].min())


def _relax(dp, src, dst, to_j, inside_j, offset, m) -> None:
    """One Held-Karp layer for disk j: fly to a sample of its circle, or visit it for free."""
    cur = dp[src]  # (S, P)
    moved = np.full((len(src), m), np.inf, dtype=np.float32)
    for lo in range(0, cur.shape[1], 256):  # chunk the (S, P, M) min-plus for memory
        block = cur[:, lo : lo + 256, None] + to_j[None, lo : lo + 256, :]
        np.minimum(moved, block.min(axis=1), out=moved)
    free = np.where(inside_j[None, :], cur, np.inf)
    new = np.minimum(dp[dst], free)
    new[:, offset : offset + m] = np.minimum(new[:, offset : offset + m], moved)
    dp[dst] = new


def mission_time_lower_bound_s(scene: Scene, cfg: Config) -> float:
    """T_lb [s]: no policy completes ``scene`` faster (derivation in the module docstring).

    Args:
        scene: the GUs (buildings are ignored: the bound holds for any city).
        cfg: slot, speed, altitude, cone and data settings.

    Returns:
        delta_s * max(sum_k n_k, ceil(P_lb / L)) [s].
    """
    k = scene.n_users
    step_m = cfg.uav.v_max_mps * cfg.slot.slot_s
    radius_m = cfg.uav.z_max_m * math.tan(cfg.radio.beta_com_rad)
    start = np.asarray(cfg.uav.start_m[:2], dtype=float)
    users = scene.users_m[:, :2]
    if k <= MAX_EXACT_USERS:
        path_m = touch_path_floor_m(start, users, radius_m, samples_per_circle(k))
    else:
        path_m = max(0.0, float(np.max(np.linalg.norm(users - start, axis=1))) - radius_m)
    path_slots = math.ceil(path_m / step_m - 1e-9)
    return cfg.slot.slot_s * max(k * service_floor_slots(cfg), path_slots)
