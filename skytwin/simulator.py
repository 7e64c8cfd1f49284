"""The world step: one UAV relay mission, slot by slot (docs/design.md section 2, steps 2-7).

Each ``Simulator.step(action)``:
    2. proposes p -> p' with the paper's kinematics over delta_s (with
       ``uav.boundary = "clamp"`` brought into the flight box first,
       ``skytwin.world.kinematics.clamp_into_box``);
    3. asks the shield (``twin``, ``snapshot`` or ``strict``); an averted move leaves the
       UAV hovering at p;
    4. otherwise tests the segment against the TRUE buildings (same clearance): a crash
       leaves the UAV at p and counts one crash;
    5. otherwise moves to p';
    6. senses at the new position (radius z tan beta_sen) and marks the communication
       footprint (radius z tan beta_com) as covered;
    7. serves one GU (TDMA): among unserved GUs within the cone (3-D distance
       <= z / cos beta_com), the target GU (first unserved in the schedule) if it is
       there, else the nearest; LoS by the true buildings; fading drawn from ``rng``;
       data min(R_bu, R_uk) * delta_2 (with ``radio.model = "raytraced"`` the two links'
       large-scale gains are read from the city's radio maps, ``skytwin.radio.radiomap``);
    8. books the slot's energy (``skytwin.energy``) from the motion flown, p to where the
       UAV ends (a vetoed or crashed slot hovers).
Reward and termination live above this layer (the env).

Choices where docs/design.md is silent:
    * ``target_user`` and both target distances refer to the target at the START of the
      slot, also when the slot completes it.
    * Ties for the nearest GU go to the lowest index.
    * Fading is drawn only in slots where a GU is served: one (2, 2) normal draw gives the
      BS-UAV (Rician) and the UAV-GU (Rician if LoS, Rayleigh if not) powers.
    * ``bits`` is not capped at the GU's remaining need; ``delivered_bit`` may exceed
      Lambda in the completing slot.
    * K is ``scene.n_users`` (the env keeps it equal to ``cfg.mission.n_users``).
    * ``step`` after ``done`` keeps flying and serves nobody (the env decides when to stop).
    * The snapshot is the whole footprint of the latest sensing (known before or not).
      A slot that ends where it began (hover, averted, crash) senses the same footprint,
      so it reveals and covers nothing new and the snapshot stays.
    * The shield sees cells, not buildings: a known cell stands as a box as tall as the
      tallest building overlapping it, so it is conservative near building edges.
    * A crash or an averted move appends the unchanged position to ``trail_m``.
    * The kinematics are ``skytwin.world.kinematics.move_floats`` (Python floats, the
      one forward map). Sensing, coverage and the
      shield's window scan are small numba kernels (``skytwin.twin``).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from skytwin.config import Config
from skytwin.energy import Propulsion
from skytwin.radio.channel import large_scale_loss_db, rate_bps
from skytwin.radio.fading import fading_power
from skytwin.twin.footprint import grid_of, radius_per_altitude
from skytwin.twin.occupancy import make_twin
from skytwin.twin.shield import SHIELD_MODES, BoxIndex, Shield
from skytwin.twin.twinmap import CoverageMap, TruthView, TwinMap
from skytwin.world.city import height_map_m
from skytwin.world.geometry import line_of_sight
from skytwin.world.kinematics import clamp_into_box, heading_rad, move_floats
from skytwin.world.scene import Scene

__all__ = ["SHIELD_MODES", "SlotOutcome", "Simulator"]


@dataclass(frozen=True)
class SlotOutcome:
    """What happened in one slot (see the field comments in the simulator spec)."""

    t: int
    position_m: np.ndarray
    proposed_m: np.ndarray
    speed_mps: float
    averted: bool
    crash: bool
    clamped: bool
    moved_m: float
    target_user: int
    target_dist_before_m: float
    target_dist_after_m: float
    served_user: int
    rate_uk_bps: float
    bits: float
    completed_user: int
    revealed_cells: int
    covered_cells: int
    done: bool
    power_w: float
    energy_j: float


def _make_outcome(**fields) -> SlotOutcome:
    """A SlotOutcome without the frozen ``__init__`` (19 ``object.__setattr__`` calls).

    The result is an ordinary frozen SlotOutcome (fields, eq, repr; assignment raises);
    a test holds it equal to ``SlotOutcome(**fields)``. It saves ~5 us of a ~60 us slot.
    """
    out = object.__new__(SlotOutcome)
    out.__dict__.update(fields)
    return out


def _frozen(values: Sequence[float]) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


class Simulator:
    """One mission: the UAV, the twin, the shield and the GUs' data (module docstring).

    Args:
        cfg: the configuration.
        scene: the true city and the K GUs.
        schedule: a permutation of range(K), the service order.
        shield_mode: one of ``SHIELD_MODES``.
        rng: the source of the fading draws.

    Attributes (read-only; arrays must not be mutated from outside):
        t: slots run so far. position_m: (3,) [m]. schedule: (K,) int.
        delivered_bit: (K,) data delivered [bit]. served: (K,) bool.
        known, known_height_m, snapshot, covered: (m, n) twin-map views (properties).
        true_height_m: (m, n) ground truth [m], for rendering and evaluation only.
        trail_m: positions, start included. averted_total, crashes_total, clamped_total
        (moves kept in the flight box by ``uav.boundary = "clamp"``): counts.
        path_length_m: distance flown [m]. energy_j: energy spent so far [J]
        (``skytwin.energy``: propulsion and communication).

    Raises:
        ValueError: for an unknown shield mode or a schedule that is not a permutation.
    """

    def __init__(
        self,
        cfg: Config,
        scene: Scene,
        schedule: Sequence[int],
        shield_mode: str,
        rng: np.random.Generator,
    ) -> None:
        self.cfg, self.scene, self.shield_mode, self._rng = cfg, scene, shield_mode, rng
        self.schedule = _check_schedule(schedule, scene.n_users)
        grid = grid_of(cfg.area)
        self._shield = Shield(cfg, grid, shield_mode)
        self._crash_index = BoxIndex(scene.box_min_m, scene.box_max_m, cfg.uav.clearance_m)
        self._los_index = BoxIndex(scene.box_min_m, scene.box_max_m, 0.0)
        self.true_height_m = height_map_m(scene, cfg.area)
        self.true_height_m.setflags(write=False)
        self._twin = make_twin(cfg, grid, self.true_height_m, rng)
        drawn = cfg.radio.los == "probability"  # its own stream: the fading stays as it is
        self._los_rng = rng.spawn(1)[0] if drawn else None
        self._traced = None
        if cfg.radio.model == "raytraced":
            from skytwin.radio.radiomap import channel_for

            self._traced = channel_for(scene, cfg)
        self.truth_view = TruthView(self.true_height_m)
        self._coverage = CoverageMap(grid)
        self._users = [tuple(u) for u in scene.users_m.tolist()]
        self._need_bit = cfg.mission.data_mbit * 1e6
        self._range_factor = 1.0 / math.cos(cfg.radio.beta_com_rad)
        self._sen_per_m = radius_per_altitude(cfg.radio.beta_sen_rad, cfg.radio.footprint)
        self._com_per_m = radius_per_altitude(cfg.radio.beta_com_rad, cfg.radio.footprint)
        self._clamp = cfg.uav.boundary == "clamp"
        self._box = (cfg.area.size_x_m, cfg.area.size_y_m, cfg.uav.z_min_m, cfg.uav.z_max_m)
        self._propulsion = Propulsion.of(cfg.energy)
        self.fleet_veto: Callable[[tuple, tuple], bool] | None = None
        """Set by a fleet (``skytwin.fleet``): True cancels move p -> q (other UAVs)."""
        self.obstacle_vetoes = True
        """False: the shield cancels only moves that leave the flight box, never one for an
        obstacle in the twin (the clairvoyant reference under noisy sensing, which knows
        the city: ``skytwin.planning.policy.OraclePlanner``); a crash is still a crash."""
        self._reset_state()

    def _reset_state(self) -> None:
        self.t = 0
        self._pos = tuple(float(v) for v in self.cfg.uav.start_m)
        self.position_m = _frozen(self._pos)
        self.trail_m = [self.position_m]
        k = self.scene.n_users
        self.delivered_bit = np.zeros(k)
        self.served = np.zeros(k, dtype=bool)
        self._queue = list(self.schedule.tolist())  # unserved GUs in schedule order
        self.averted_total = self.crashes_total = self.clamped_total = 0
        self.spurious_vetoes_total = 0
        self.path_length_m = 0.0
        self.energy_j = 0.0
        self._sensed_at: tuple | None = None
        self._sense_and_cover()

    # read-only views -----------------------------------------------------------------
    @property
    def known(self) -> np.ndarray:
        """(m, n) bool: cells revealed so far this episode (the twin map)."""
        return self._twin.known

    @property
    def known_height_m(self) -> np.ndarray:
        """(m, n) revealed heights [m], 0 where unknown or empty."""
        return self._twin.known_height_m

    @property
    def snapshot(self) -> np.ndarray:
        """(m, n) bool: the cells of the most recent sensing footprint."""
        return self._twin.snapshot

    @property
    def snapshot_source_m(self) -> np.ndarray:
        """(m, n) heights the snapshot mode reads on snapshot cells (this slot's echoes)."""
        return self._twin.snapshot_source_m

    @property
    def covered(self) -> np.ndarray:
        """(m, n) bool: cells ever covered by the communication footprint."""
        return self._coverage.covered

    def target_user(self) -> int:
        """The first unserved GU in the schedule, -1 when all are served."""
        return self._queue[0] if self._queue else -1

    def state_height_m(self) -> np.ndarray:
        """(m, n) heights the shield and the state see [m].

        twin/strict: the known heights; snapshot: the known heights on the latest sensing
        footprint only, 0 elsewhere (a fresh array).
        """
        if self.shield_mode == "snapshot":
            return self._twin.snapshot_height_m()
        return self._twin.known_height_m

    def state_seen(self) -> np.ndarray:
        """(m, n) bool: the cells the shield and the state have seen.

        twin/strict: the known cells; snapshot: the latest sensing footprint.
        """
        return self._twin.snapshot if self.shield_mode == "snapshot" else self._twin.known

    # the slot ------------------------------------------------------------------------
    def step(self, action: np.ndarray) -> SlotOutcome:
        """Run one slot (docs/design.md section 2, steps 2-7) for an action in [-1, 1]^3."""
        p = self._pos
        q, speed = move_floats(p, action, self.cfg.uav.v_max_mps, self.cfg.slot.slot_s)
        clamped = False
        if self._clamp:  # uav.boundary = "clamp": keep the move inside the flight box
            q, clamped = clamp_into_box(p, q, heading_rad(action), self._box)
            self.clamped_total += clamped
        self.t += 1
        target = self.target_user()
        averted, crash = self._fly(p, q)
        revealed, covered = self._sense_and_cover()
        served, rate_uk, bits, completed = self._serve(target)
        new = self._pos
        slot_s = self.cfg.slot.slot_s
        energy_j = self._propulsion.slot_energy_j(
            math.hypot(new[0] - p[0], new[1] - p[1]), new[2] - p[2], slot_s
        )
        self.energy_j += energy_j
        return _make_outcome(
            t=self.t,
            position_m=self.position_m,
            proposed_m=_frozen(q),
            speed_mps=speed,
            averted=averted,
            crash=crash,
            clamped=clamped,
            moved_m=math.dist(p, new),
            target_user=target,
            target_dist_before_m=self._dist_to(target, p),
            target_dist_after_m=self._dist_to(target, new),
            served_user=served,
            rate_uk_bps=rate_uk,
            bits=bits,
            completed_user=completed,
            revealed_cells=revealed,
            covered_cells=covered,
            done=not self._queue,
            power_w=energy_j / slot_s,
            energy_j=energy_j,
        )

    def fork(self, boundary: str | None = None, shield_mode: str | None = None) -> Simulator:
        """An independent copy of the mission as it stands, to fly ahead on (a look-ahead).

        Everything is copied: position, twin, coverage, data delivered, counts and the RNG
        state, so the copy flown with the same actions draws the same fading and echoes and
        ends the same way. ``boundary`` (``veto`` or ``clamp``) lets the copy fly under
        another band rule, the one world setting a method chooses (``Method.config``), and
        ``shield_mode`` under another shield mode (what its shield and state read of the
        same twin). A fleet's veto is not carried over (the other UAVs are not copied).
        """
        veto, self.fleet_veto = self.fleet_veto, None
        try:
            twin = copy.deepcopy(self)
        finally:
            self.fleet_veto = veto
        if boundary is not None and boundary != self.cfg.uav.boundary:
            twin.cfg = self.cfg.override({"uav.boundary": boundary})
            twin._clamp = boundary == "clamp"
        if shield_mode is not None and shield_mode != self.shield_mode:
            twin.shield_mode = shield_mode
            twin._shield = Shield(twin.cfg, grid_of(twin.cfg.area), shield_mode)
        return twin

    def use_twin(self, twin: TwinMap) -> None:
        """Sense into ``twin`` from now on (a fleet's shared map), starting here and now."""
        self._twin = twin
        self._sensed_at = None
        self._sense_and_cover()

    @property
    def twin(self) -> TwinMap:
        """The twin map this UAV senses into and its shield reads."""
        return self._twin

    def _fly(self, p: tuple, q: tuple) -> tuple[bool, bool]:
        """Steps 3-5: shield, crash test, move. Returns (averted, crash)."""
        if self.obstacle_vetoes:
            shield = self._shield.averted(p, q, self._twin)
        else:
            shield = self._shield.leaves_area(q)
        if shield or (self.fleet_veto is not None and self.fleet_veto(p, q)):
            self.averted_total += 1
            if (  # counted (and reported) for noisy sensing only
                shield
                and not self._twin.exact
                and not self._shield.leaves_area(q)
                and not self._crash_index.segment_hits(p, q)
            ):
                self.spurious_vetoes_total += 1  # cancelled for an obstacle that is not there
            averted, crash = True, False
        elif self._crash_index.segment_hits(p, q):
            self.crashes_total += 1
            averted, crash = False, True
        else:
            self.path_length_m += math.dist(p, q)
            self._pos = q
            self.position_m = _frozen(q)
            averted = crash = False
        self.trail_m.append(self.position_m)
        return averted, crash

    def _sense_and_cover(self) -> tuple[int, int]:
        """Step 6: the twin's look from here (``TwinMap.look``), the footprints marked.

        A twin that sees nothing new from where it last looked (the perfect one) is not
        asked again while the UAV stays, so the snapshot stays as it is.
        """
        if self._sensed_at == self._pos and not self._twin.looks_every_slot:
            return 0, 0
        self._sensed_at = self._pos
        z = self._pos[2]
        return self._twin.look(self._pos, z * self._sen_per_m, z * self._com_per_m, self._coverage)

    def _dist_to(self, user: int, pos: tuple) -> float:
        return math.dist(pos, self._users[user]) if user >= 0 else math.nan

    def _choose_user(self, target: int) -> int:
        """The GU served this slot: target if inside the cone, else the nearest; -1 if none."""
        pos = self._pos
        reach = pos[2] * self._range_factor
        if target >= 0 and math.dist(pos, self._users[target]) <= reach:
            return target
        best, best_d = -1, math.inf
        for k in self._queue:
            d = math.dist(pos, self._users[k])
            if d <= reach and (d < best_d or (d == best_d and k < best)):
                best, best_d = k, d
        return best

    def _serve(self, target: int) -> tuple[int, float, float, int]:
        """Step 7. Returns (served_user, rate_uk_bps, bits, completed_user)."""
        k = self._choose_user(target)
        if k < 0:
            return -1, 0.0, 0.0, -1
        r_bu, r_uk = self._rates_bps(k)
        bits = min(r_bu, r_uk) * self.cfg.slot.delta2_s
        self.delivered_bit[k] += bits
        if self.delivered_bit[k] < self._need_bit:
            return k, r_uk, bits, -1
        self.served[k] = True
        self._queue.remove(k)
        return k, r_uk, bits, k

    def _rates_bps(self, k: int) -> tuple[float, float]:
        """(R_bu, R_uk) this slot for GU k, with fading from the simulator's rng."""
        radio, pos, user = self.cfg.radio, self._pos, self._users[k]
        dist = np.array([math.dist(pos, radio.bs_m), math.dist(pos, user)])
        link_los = self._link_los(pos, user)
        if self._traced is not None:
            loss = self._traced.loss_db(pos, k)
        else:
            loss = large_scale_loss_db(dist, link_los, radio, pos[2])
        power = fading_power(self._rng, link_los, radio)
        r_bu, r_uk = rate_bps(np.array([radio.p_bs_dbm, radio.p_uav_dbm]), loss, power, radio)
        return float(r_bu), float(r_uk)

    def _link_los(self, pos: tuple, user: tuple) -> np.ndarray:
        """(2,) bool: LoS of the BS-UAV and the UAV-GU link this slot (``radio.los``).

        ``geometry``: the BS-UAV link always (the paper), the UAV-GU link where its segment
        meets no building. ``probability``: each drawn from the 3GPP model's LoS probability
        at the UAV's height and the links' horizontal distances.
        """
        if self._los_rng is not None:
            from skytwin.radio.aerial import los_probability

            bs = self.cfg.radio.bs_m
            d2 = np.array([math.dist(pos[:2], bs[:2]), math.dist(pos[:2], user[:2])])
            return self._los_rng.random(2) < los_probability(self.cfg.radio.model, d2, pos[2])
        boxes = self._los_index.candidates(pos, user)
        los = not boxes or bool(
            line_of_sight(pos, user, self.scene.box_min_m[boxes], self.scene.box_max_m[boxes])[0]
        )
        return np.array([True, los])


def _check_schedule(schedule: Sequence[int], n_users: int) -> np.ndarray:
    """The schedule as a read-only (K,) int array; ValueError unless a permutation of range(K)."""
    arr = np.asarray(schedule)
    ok = arr.shape == (n_users,) and np.issubdtype(arr.dtype, np.integer)
    if not ok or not np.array_equal(np.sort(arr), np.arange(n_users)):
        raise ValueError(
            f"schedule = {list(np.ravel(schedule))!r} must be a permutation of range({n_users})"
        )
    arr = arr.astype(int)
    arr.setflags(write=False)
    return arr
