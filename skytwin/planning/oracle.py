"""The full-knowledge planner: the near-optimal reference (it alone reads the true city).

Plan (numpy only, :func:`plan_oracle`):
1. Map: the true height map on the state grid (``height_map_m``), merged into boxes;
   every building is thus grown to whole cells (what the twin would learn) and, in
   the path search, by the clearance plus ``margin_m``, so the plan is never averted by
   the shield nor within the clearance of a true building.
2. For each cruise altitude z in ``altitudes_m``: service points of every GU at z
   (inside the cone, LoS by the true buildings, slots from the derated mean rate), the
   exact shortest legs between them (visibility graph at z, with a straight 3-D first
   leg from the start where it is safe), an exact visiting order by Held-Karp over
   (visited GUs, service point) on coarse points (K <= 12), then the exact best points
   along that order on fine points (Viterbi, for the ``FINE_ALTITUDES`` altitudes with
   the best coarse plans). Costs are slots of the slot model.
3. Keep the altitude with the fewest planned slots. When none of them gives every GU a
   service point (a GU hemmed in by tall buildings in a dense city), the same search
   runs again over ``FALLBACK_ALTITUDES_M`` (lower altitudes reach such a GU from the
   open side); only when that fails too is the scenario unplannable.

Flying (:class:`RouteFollower`): 48 m along the route per slot (the last step of a leg
ends on the service point), hover on the service point until the GU is served, skip
GUs that were served on the way (the simulator serves the target or the nearest GU in
the cone), all under :class:`~skytwin.planning.guard.Guard`.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.config import Config
from skytwin.planning.control import PolylineWalker
from skytwin.planning.paths import height_boxes
from skytwin.planning.route import (
    AltitudePlan,
    Route,
    Visit,
    chain_costs,
    cruise_altitudes_m,
    slot_cost,
)
from skytwin.planning.service import Candidates, service_candidates
from skytwin.planning.tour import best_chain, held_karp_order
from skytwin.radio.channel import free_space_loss_db
from skytwin.world.city import height_map_m
from skytwin.world.scene import Scene

ALTITUDE_OFFSETS_M = (-10.0, 0.0, 10.0)
"""Cruise altitudes tried around the best single-slot altitude [m] (plus z_max)."""

COARSE = {"n_angles": 8, "fractions": (1.0, 0.55)}
FINE = {"n_angles": 36, "fractions": (1.0, 0.85, 0.7, 0.55, 0.4, 0.25)}
FINE_ALTITUDES = 2
"""The fine stage runs for this many altitudes, the best by the coarse plan."""
FALLBACK_STEP_M = 10.0
"""Spacing of the fallback cruise altitudes, from z_min to z_max [m]."""
FINE_ORDER_MAX_USERS = 2
"""Up to this K the Held-Karp order runs on the fine points directly."""
LOS_PAD_M = 0.5
"""LoS is checked against the true buildings grown by this much (robust to rounding)."""


def plan_oracle(
    cfg: Config,
    scene: Scene,
    altitudes_m=None,
    fade_margin_db: float = 2.0,
    margin_m: float = 1.0,
) -> Route:
    """The oracle's route for ``scene`` (module docstring).

    Args:
        cfg: the configuration.
        scene: the true city and the GUs.
        altitudes_m: cruise altitudes to try; None: :func:`default_altitudes_m`.
        fade_margin_db: fading margin of the service-slot estimate [dB].
        margin_m: distance kept beyond the clearance [m].

    Raises:
        ValueError: when no altitude gives every GU a reachable service point.
    """
    boxes = height_boxes(height_map_m(scene, cfg.area), cfg.area)
    los_boxes = (scene.box_min_m - LOS_PAD_M, scene.box_max_m + LOS_PAD_M)
    fallback = altitudes_m is None
    if altitudes_m is None:
        altitudes_m = default_altitudes_m(cfg, fade_margin_db)
    best = _best_route(cfg, scene, boxes, los_boxes, altitudes_m, fade_margin_db, margin_m)
    if best is None and fallback:
        altitudes_m = fallback_altitudes_m(cfg)
        best = _best_route(cfg, scene, boxes, los_boxes, altitudes_m, fade_margin_db, margin_m)
    if best is None:
        raise ValueError(f"no cruise altitude in {list(altitudes_m)} reaches every GU")
    return best


def reachable_users(cfg: Config, scene: Scene, altitudes_m, fade_margin_db: float = 2.0) -> list:
    """The largest set of GUs that all have a service point at one altitude.

    Over ``altitudes_m``; a GU hemmed in by buildings above the ceiling may have none.
    """
    boxes = height_boxes(height_map_m(scene, cfg.area), cfg.area)
    los_boxes = (scene.box_min_m - LOS_PAD_M, scene.box_max_m + LOS_PAD_M)
    best: list = []
    for z in cruise_altitudes_m(cfg, altitudes_m):
        plan = AltitudePlan(cfg, boxes, z, 1.0)
        ok = [
            k
            for k, u in enumerate(scene.users_m)
            if len(_cands(plan, cfg, u, los_boxes, fade_margin_db, COARSE).slots) > 0
        ]
        best = ok if len(ok) > len(best) else best
    return best


def fallback_altitudes_m(cfg: Config) -> list[float]:
    """Every ``FALLBACK_STEP_M`` from z_min to z_max (the second try of :func:`plan_oracle`)."""
    z = np.arange(cfg.uav.z_min_m + FALLBACK_STEP_M, cfg.uav.z_max_m, FALLBACK_STEP_M)
    return [*map(float, z), cfg.uav.z_max_m]


def _best_route(cfg, scene, boxes, los_boxes, altitudes_m, fade_margin_db, margin_m):
    """The route of fewest planned slots over ``altitudes_m``, or None."""
    start = np.asarray(cfg.uav.start_m, dtype=float)
    coarse = []
    for z in cruise_altitudes_m(cfg, altitudes_m):
        plan = AltitudePlan(cfg, boxes, z, margin_m)
        found = _coarse_at(plan, cfg, scene.users_m, start, los_boxes, fade_margin_db)
        if found is not None:
            coarse.append((found[0], plan, found[1]))
    best: Route | None = None
    for _, plan, order in sorted(coarse, key=lambda c: c[0])[:FINE_ALTITUDES]:
        route = _fine_at(plan, cfg, scene.users_m, start, los_boxes, fade_margin_db, order)
        if route is not None and (best is None or route.planned_slots < best.planned_slots):
            best = route
    return best


def default_altitudes_m(cfg: Config, fade_margin_db: float) -> list[float]:
    """z* + offsets and z_max, where z* = d1 cos(beta_com) widens the one-slot disk most.

    d1 is the distance at which the derated LoS rate carries Lambda in one slot; the
    horizontal reach of one-slot service, min(z tan beta, sqrt(d1^2 - z^2)), peaks at z*.
    """
    radio = cfg.radio
    fade_db = fade_margin_db if radio.fading else 0.0
    need = 2.0 ** (cfg.mission.data_mbit * 1e6 / (radio.bandwidth_hz * cfg.slot.delta2_s)) - 1
    max_loss_db = radio.p_uav_dbm - radio.noise_dbm - 10 * math.log10(need) - fade_db
    fspl_1m = float(free_space_loss_db(1.0, radio.carrier_hz))
    d1 = 10.0 ** ((max_loss_db - radio.gamma_los_db - fspl_1m) / 20.0)
    z_star = d1 * math.cos(radio.beta_com_rad)
    return [z_star + dz for dz in ALTITUDE_OFFSETS_M] + [cfg.uav.z_max_m]


def _cands(plan, cfg, user_m, los_boxes, fade_db, opts: dict) -> Candidates:
    return service_candidates(
        user_m, plan.z, cfg, los_boxes, plan.blocked_rects, fade_margin_db=fade_db, **opts
    )


def _coarse_at(plan, cfg, users_m, start, los_boxes, fade_db):
    """(planned slots, GU order) from the coarse points at one altitude, or None."""
    opts = FINE if len(users_m) <= FINE_ORDER_MAX_USERS else COARSE
    coarse = [_cands(plan, cfg, u, los_boxes, fade_db, opts) for u in users_m]
    if any(len(c.slots) == 0 for c in coarse):
        return None
    order, total = _coarse_order(plan, start, coarse)
    return (total, order) if math.isfinite(total) else None


def _fine_at(plan, cfg, users_m, start, los_boxes, fade_db, order) -> Route | None:
    """The best points along ``order`` on the fine points (plus the coarse ones), or None."""
    fine = []
    for k in order:
        a = _cands(plan, cfg, users_m[k], los_boxes, fade_db, FINE)
        fine.append(_merge(a, _cands(plan, cfg, users_m[k], los_boxes, fade_db, COARSE)))
    first, pairs = chain_costs(plan, start, fine)
    idx, total = best_chain(first, pairs)
    if not math.isfinite(total):
        return None
    visits = [
        Visit(k, fine[i].points_m[j], int(fine[i].slots[j]))
        for i, (k, j) in enumerate(zip(order, idx, strict=True))
    ]
    return Route(plan, visits, total) if _attach_waypoints(plan, start, visits) else None


def _merge(a: Candidates, b: Candidates) -> Candidates:
    """Union of two candidate sets (the fine set always contains the coarse one)."""
    return Candidates(np.vstack((a.points_m, b.points_m)), np.concatenate((a.slots, b.slots)))


def _coarse_order(plan: AltitudePlan, start, coarse: list[Candidates]) -> tuple[list[int], float]:
    """GU order from exact Held-Karp over (visited GUs, coarse service point)."""
    pts = np.vstack([c.points_m for c in coarse])
    slots = np.concatenate([c.slots for c in coarse])
    group = np.concatenate([np.full(len(c.slots), k) for k, c in enumerate(coarse)])
    first = slot_cost(plan.start_lengths_m(start, pts), slots, plan.step_m)
    pair = slot_cost(plan.leg_lengths_m(pts, pts), slots[None, :], plan.step_m)
    seq = held_karp_order(first, pair, group)
    total = first[seq[0]] + sum(pair[a, b] for a, b in zip(seq[:-1], seq[1:], strict=True))
    return [int(group[c]) for c in seq], float(total)


def _attach_waypoints(plan: AltitudePlan, start, visits: list[Visit]) -> bool:
    """Fill each visit's leg; False if a leg cannot be rebuilt."""
    here = start
    for i, v in enumerate(visits):
        wps = plan.waypoints(here, v.point_m, straight=i == 0)
        if wps is None:
            return False
        v.waypoints_m = wps
        here = v.point_m
    return True


class RouteFollower:
    """Flies a :class:`Route` slot by slot (see the module docstring).

    Args:
        route: the plan.
        step_m: the slot step L = v_max delta_s [m].
    """

    def __init__(self, route: Route, step_m: float) -> None:
        self.route = route
        self.step_m = step_m
        self.index = 0
        first = route.visits[0].waypoints_m if route.visits else []
        self.walker = PolylineWalker(first, route.plan.chord_ok)

    def target_point(self, position_m: np.ndarray, served: np.ndarray) -> np.ndarray:
        """Where the UAV should be at the end of this slot [m] (the position to hover)."""
        self._skip_served(position_m, served)
        if self.index >= len(self.route.visits):
            return np.asarray(position_m, dtype=float)
        return self.walker.next_point(position_m, self.step_m)

    def _skip_served(self, position_m, served) -> None:
        """Advance past served GUs; re-route from here to the next unserved visit."""
        visits = self.route.visits
        moved = False
        while self.index < len(visits) and served[visits[self.index].user]:
            self.index += 1
            moved = True
        if moved and self.index < len(visits):
            goal = visits[self.index].point_m
            wps = self.route.plan.waypoints(np.asarray(position_m, float), goal, straight=True)
            self.walker.set(wps if wps is not None else [goal])
