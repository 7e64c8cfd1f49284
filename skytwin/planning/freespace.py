"""The free-space replanner: the standard classical planner for unknown terrain.

Navigation in unknown terrain plans as if every cell not known to be blocked were free
and replans when the map learns otherwise (the free-space assumption of D* Lite
navigation, Koenig and Likhachev 2002). ``planner-free`` does exactly that on the twin:

- **Map**: the twin's known buildings (``sim.known_height_m``); unknown cells are free,
  for the path *and* for the LoS judgement of a service point.
- **Service point and altitude, as the oracle chooses them**: for the target GU every
  cruise altitude of the oracle (:func:`~skytwin.planning.oracle.default_altitudes_m`:
  the altitude whose one-slot service disk is widest, +-10 m, and z_max) is tried and
  the point of fewest slots to reach and serve, plus the look-ahead to the next GU, is
  kept (:class:`~skytwin.planning.twin.TwinReplanner`'s cost). ``planner-twin`` flies
  one fixed 110 m cruise altitude.
- **The sensor horizon**: an altitude is tried only where one slot's move stays inside
  what the UAV senses, z tan(beta_sen) >= v_max delta_s + clearance + a cell diagonal
  (:func:`horizon_altitude_m`, 116 m with the paper's numbers); lower altitudes are
  raised to it, and from the start the UAV first climbs straight up to it. Free-space
  navigation assumes the robot senses before it moves; measured without this rule on
  10 ``regulated-heavy`` cities: every mission crashed
  within 255 m, flying blind at the oracle's 20-30 m.
- **Replanning** whenever the target changes or the twin learns a new building cell.
- **Execution** under a :class:`~skytwin.planning.guard.Guard` in the env's own shield
  view: in ``twin`` (``planner-free``) unknown cells are free to fly (a crash into a
  building the twin has not seen is possible, as for any DT-assisted method); in
  ``strict`` (``planner-free-strict``) the guard never enters an unsensed cell.
  ``planner-twin`` always executes in the strict view.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.config import Config
from skytwin.planning.oracle import default_altitudes_m
from skytwin.planning.paths import height_boxes
from skytwin.planning.route import AltitudePlan, cruise_altitudes_m, slot_cost
from skytwin.planning.service import service_candidates
from skytwin.planning.twin import FALLBACK_ALTITUDES_M, TwinReplanner, _next_user

MAX_SERVICE_SLOTS = 100
"""Service points needing up to this many slots are kept (``planner-twin`` keeps 4, which
leaves no point at its cruise altitude once a GU needs 50 Mbit)."""


def horizon_altitude_m(cfg: Config) -> float:
    """The lowest altitude at which one full-speed slot stays inside the sensed disk [m]."""
    cell_diag = math.hypot(cfg.area.cell_x_m, cfg.area.cell_y_m)
    reach = cfg.uav.v_max_mps * cfg.slot.slot_s + cfg.uav.clearance_m + cell_diag
    return reach / math.tan(cfg.radio.beta_sen_rad)


class FreeSpaceReplanner(TwinReplanner):
    """:class:`TwinReplanner` with the oracle's altitude choice per target (module doc).

    Args:
        cfg: the configuration.
        users_m: (K, 3) GU positions [m].
        fade_margin_db: fading margin of the slot estimate [dB].
        margin_m: distance kept beyond the clearance in the path search [m].
    """

    def __init__(
        self, cfg: Config, users_m: np.ndarray, fade_margin_db: float = 2.0, margin_m: float = 1.0
    ) -> None:
        super().__init__(cfg, users_m, fade_margin_db=fade_margin_db, margin_m=margin_m)
        floor = horizon_altitude_m(cfg)
        wanted = [max(z, floor) for z in default_altitudes_m(cfg, fade_margin_db)]
        self.altitudes_m = cruise_altitudes_m(cfg, wanted)

    def _plan(self, sim, k: int, pos: np.ndarray) -> list[np.ndarray]:
        """Waypoints to the best service point of GU k over the oracle's altitudes."""
        boxes = height_boxes(sim.known_height_m, self.cfg.area)
        nxt = _next_user(sim, k)
        for altitudes in (self.altitudes_m, cruise_altitudes_m(self.cfg, FALLBACK_ALTITUDES_M)):
            best = min(
                (
                    self._best_at(
                        AltitudePlan(self.cfg, boxes, z, self.margin_m), boxes, k, nxt, pos
                    )
                    for z in altitudes
                ),
                key=lambda found: found[0],
            )
            if math.isfinite(best[0]):
                self._chord_ok = best[1].chord_ok
                return best[1].waypoints(pos, best[2], straight=True)
        self._chord_ok = AltitudePlan(self.cfg, boxes, self.cruise_m, self.margin_m).chord_ok
        return []

    def _best_at(self, plan, boxes, k: int, nxt: int, pos: np.ndarray):
        """(cost in slots, plan, service point) at the plan's altitude; cost inf if none."""
        cand = service_candidates(
            self.users_m[k],
            plan.z,
            self.cfg,
            boxes,
            plan.blocked_rects,
            fade_margin_db=self.fade_margin_db,
            max_slots=MAX_SERVICE_SLOTS,
        )
        if len(cand.slots) == 0:
            return math.inf, plan, None
        cost = slot_cost(plan.leg_lengths_m(pos, cand.points_m)[0], cand.slots, self.step_m)
        if nxt >= 0:
            reach = plan.z * math.tan(self.cfg.radio.beta_com_rad)
            gap = np.linalg.norm(cand.points_m[:, :2] - self.users_m[nxt][:2], axis=1) - reach
            cost = cost + np.maximum(gap, 0.0) / self.step_m
        best = int(np.argmin(cost))
        return float(cost[best]), plan, cand.points_m[best]
