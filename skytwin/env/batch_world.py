"""The world of N missions stepped together: the batched counterpart of ``skytwin.simulator``.

:class:`BatchWorld` holds N cities in arrays over the batch (positions, GUs, schedules,
padded building boxes, the twin's maps, coverage, data) and runs the slot of
docs/design.md section 2 for all of them at once: one compiled (numba) pass over the
batch proposes the move (the paper's kinematics, with ``uav.boundary = "clamp"`` kept in
the flight box), asks the shield (``twin``, ``snapshot`` or ``strict``), tests the move
against the true buildings, moves, senses and covers (the single simulator's own sensing
kernel) and picks the GU served with its LoS; then the fading is drawn (one (2, 2)
normal draw per served mission, from that mission's own ``Generator``, as
``Simulator`` draws it, so each mission's random stream is the single env's) and the
rates and data are computed in numpy over the served missions. The substituting
shield's search (``batch_substitute.substitute_actions``) and the slot's geometry
(``batch_geometry``) are compiled the same way.

It is the same slot as ``Simulator.step``: the comparisons (flags, cells, the GU served)
are the same tests on the same numbers, and the floats agree to rounding. Where the
single simulator calls ``math.dist`` (a compensated norm) this module takes
``sqrt(dx^2 + dy^2 + dz^2)``: distances, path lengths and the clamp's horizontal leg may
differ in the last bit (tests/test_vector_env.py states the tolerance). Perfect
sensing only (``sensing.model = "none"``); the fleet's veto does not exist here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from skytwin.config import Config
from skytwin.energy import Propulsion
from skytwin.env.batch_geometry import (
    SNAPSHOT,
    _boxes_hit,
    dist3,
    end_point,
    hits_known,
    leaves_area,
)
from skytwin.radio.channel import large_scale_loss_db, rate_bps
from skytwin.radio.fading import _rician_from_normals
from skytwin.simulator import _check_schedule
from skytwin.twin.footprint import grid_of, radius_per_altitude
from skytwin.twin.shield import SHIELD_MODES
from skytwin.twin.twinmap import _sense_cover_kernel
from skytwin.world.city import height_map_m
from skytwin.world.scene import Scene


@dataclass
class BatchOutcome:
    """What happened in one slot, per mission: (N,) arrays, fields as ``SlotOutcome``'s.

    Rows of missions that did not step this slot hold what the arrays held before.
    """

    speed_mps: np.ndarray
    averted: np.ndarray
    crash: np.ndarray
    clamped: np.ndarray
    target_user: np.ndarray
    target_dist_before_m: np.ndarray
    target_dist_after_m: np.ndarray
    served_user: np.ndarray
    rate_uk_bps: np.ndarray
    bits: np.ndarray
    completed_user: np.ndarray
    revealed_cells: np.ndarray
    covered_cells: np.ndarray
    done: np.ndarray


def _empty_outcome(n: int) -> BatchOutcome:
    f, b, i = (lambda: np.zeros(n)), (lambda: np.zeros(n, bool)), (lambda: np.full(n, -1))
    return BatchOutcome(f(), b(), b(), b(), i(), f(), f(), i(), f(), f(), i(), i(), i(), b())


class BatchWorld:
    """N missions of one config and shield mode, stepped together (module docstring).

    Args:
        cfg: the configuration (every mission shares it).
        num_envs: N.
        shield_mode: one of ``SHIELD_MODES``.

    Attributes (arrays over the batch, read-only from outside): pos_m (N, 3), t (N,),
    served (N, K), delivered_bit (N, K), schedule (N, K), users_m (N, K, 3), known,
    known_height_m, snapshot, covered, true_height_m (N, m, n), averted_total,
    crashes_total, clamped_total, path_length_m, energy_j (N,).
    """

    def __init__(self, cfg: Config, num_envs: int, shield_mode: str) -> None:
        if cfg.radio.los != "geometry":
            raise ValueError(
                f"radio.los = {cfg.radio.los!r} is not batched yet; the batched env draws no"
                " LoS (radio.los = 'geometry')"
            )
        if cfg.radio.model == "raytraced":
            raise ValueError(
                "radio.model = 'raytraced' is not batched yet; the batched env reads a formula"
                " (fly the ray-traced channel with the single env)"
            )
        if not cfg.sensing.exact:
            raise ValueError(
                f"sensing.model = {cfg.sensing.model!r} is not batched yet; the batched env"
                " has perfect sensing only (sensing.model = 'none')"
            )
        self.cfg, self.num_envs, self.mode = cfg, num_envs, SHIELD_MODES.index(shield_mode)
        self.grid = grid_of(cfg.area)
        n, k, shape = num_envs, cfg.mission.n_users, (num_envs, cfg.area.grid_m, cfg.area.grid_n)
        self.pos_m, self.sensed_at_m = np.zeros((n, 3)), np.full((n, 3), np.nan)
        self.t = np.zeros(n, dtype=np.int64)
        self.served, self.delivered_bit = np.zeros((n, k), bool), np.zeros((n, k))
        self.schedule = np.tile(np.arange(k), (n, 1))
        self.users_m = np.zeros((n, k, 3))
        self.box_min_m, self.box_max_m = np.zeros((n, 0, 3)), np.zeros((n, 0, 3))
        self.n_boxes = np.zeros(n, dtype=np.int64)
        self.true_height_m, self.known_height_m = np.zeros(shape), np.zeros(shape)
        self.known, self.snapshot, self.covered = (np.zeros(shape, bool) for _ in range(3))
        self.snap_box = np.zeros((n, 4), dtype=np.int64)
        self.averted_total, self.crashes_total, self.clamped_total = (
            np.zeros(n, dtype=np.int64) for _ in range(3)
        )
        self.path_length_m, self.energy_j = np.zeros(n), np.zeros(n)
        self._propulsion = Propulsion.of(cfg.energy)
        self.outcome = _empty_outcome(n)
        self._params = _world_params(cfg)
        self._need_bit = cfg.mission.data_mbit * 1e6

    # missions ------------------------------------------------------------------------
    def load(self, i: int, scene: Scene, schedule: np.ndarray) -> None:
        """Start mission ``i`` on ``scene`` with ``schedule`` (``Simulator.__init__``)."""
        schedule = _check_schedule(schedule, scene.n_users)
        self._fit_boxes(scene.n_buildings)
        b = scene.n_buildings
        self.box_min_m[i, :b], self.box_max_m[i, :b], self.n_boxes[i] = (
            scene.box_min_m,
            scene.box_max_m,
            b,
        )
        self.users_m[i], self.schedule[i] = scene.users_m, schedule
        self.true_height_m[i] = height_map_m(scene, self.cfg.area)
        for arr in (self.known, self.snapshot, self.covered, self.served):
            arr[i] = False
        for arr in (self.known_height_m, self.delivered_bit, self.snap_box):
            arr[i] = 0
        self.pos_m[i] = self.cfg.uav.start_m
        self.t[i] = self.averted_total[i] = self.crashes_total[i] = self.clamped_total[i] = 0
        self.path_length_m[i] = self.energy_j[i] = 0.0
        self._sense_start(i)

    def _fit_boxes(self, b: int) -> None:
        """Grow the padded box arrays to hold ``b`` boxes a mission."""
        have = self.box_min_m.shape[1]
        if b > have:
            pad = ((0, 0), (0, b - have), (0, 0))
            self.box_min_m, self.box_max_m = (
                np.pad(self.box_min_m, pad),
                np.pad(self.box_max_m, pad),
            )

    def _sense_start(self, i: int) -> None:
        """The first sensing at the start position (``Simulator._reset_state``)."""
        g, (x, y, z) = self.grid, self.pos_m[i].tolist()
        self.sensed_at_m[i] = self.pos_m[i]
        sen_per_m, com_per_m = self._params[10], self._params[11]
        _sense_cover_kernel(
            self.known[i], self.known_height_m[i], self.true_height_m[i], self.snapshot[i],
            self.covered[i], self.snap_box[i], g.centres_x_m, g.centres_y_m, g.cell_x_m,
            g.cell_y_m, x, y, z * sen_per_m, z * com_per_m,
        )  # fmt: skip

    def target_user(self) -> np.ndarray:
        """(N,) the first unserved GU of each schedule, -1 when all are served."""
        return _targets(self.schedule, self.served)

    def state_height_m(self, i: int) -> np.ndarray:
        """Mission ``i``'s heights the shield and the state see (``Simulator.state_height_m``)."""
        if self.mode == SNAPSHOT:
            return np.where(self.snapshot[i], self.known_height_m[i], 0.0)
        return self.known_height_m[i]

    # the slot ------------------------------------------------------------------------
    def step(self, actions: np.ndarray, active: np.ndarray, rngs: list) -> BatchOutcome:
        """Run one slot for the missions where ``active`` holds.

        Args:
            actions: (N, 3) env actions in [-1, 1] (float64; rows of inactive missions
                are ignored).
            active: (N,) bool.
            rngs: the N missions' ``Generator``s (the fading draws).
        """
        out, g = self.outcome, self.grid
        los = np.zeros(self.num_envs, bool)
        dist_bs, dist_user = np.zeros(self.num_envs), np.zeros(self.num_envs)
        before_m = self.pos_m.copy()
        _fly_kernel(
            active, np.ascontiguousarray(actions, dtype=np.float64), self._params, self.mode,
            self.pos_m, self.sensed_at_m, self.t, self.served, self.schedule, self.users_m,
            self.box_min_m, self.box_max_m, self.n_boxes, self.known, self.known_height_m,
            self.true_height_m, self.snapshot, self.snap_box, self.covered,
            g.centres_x_m, g.centres_y_m, g.edges_x_m, g.edges_y_m,
            self.averted_total, self.crashes_total, self.clamped_total, self.path_length_m,
            out.speed_mps, out.averted, out.crash, out.clamped, out.target_user,
            out.target_dist_before_m, out.target_dist_after_m, out.served_user,
            out.revealed_cells, out.covered_cells, los, dist_bs, dist_user,
        )  # fmt: skip
        self._serve(active, los, dist_bs, dist_user, rngs)
        self._book_energy(before_m, active)
        return out

    def _book_energy(self, before_m: np.ndarray, active: np.ndarray) -> None:
        """Step 8: the stepped missions' slot energy, from the motion flown."""
        d = self.pos_m - before_m
        slot_j = self._propulsion.slot_energy_j(
            np.hypot(d[:, 0], d[:, 1]), d[:, 2], self.cfg.slot.slot_s
        )
        self.energy_j[active] += slot_j[active]

    def _serve(self, active, los, dist_bs, dist_user, rngs) -> None:
        """Step 7 for every mission that serves a GU: fading, rates, data, completion."""
        out, radio = self.outcome, self.cfg.radio
        out.rate_uk_bps[active], out.bits[active], out.completed_user[active] = 0.0, 0.0, -1
        idx = np.flatnonzero(active & (out.served_user >= 0))
        if len(idx):
            k = out.served_user[idx]
            link_los = np.column_stack([np.ones(len(idx), bool), los[idx]])
            loss = large_scale_loss_db(
                np.column_stack([dist_bs[idx], dist_user[idx]]),
                link_los,
                radio,
                self.pos_m[idx, 2:3],
            )
            power = _fading(rngs, idx, link_los, radio)
            tx = np.array([radio.p_bs_dbm, radio.p_uav_dbm])
            rates = rate_bps(tx, loss, power, radio)
            bits = np.minimum(rates[:, 0], rates[:, 1]) * self.cfg.slot.delta2_s
            self.delivered_bit[idx, k] += bits
            done = self.delivered_bit[idx, k] >= self._need_bit
            self.served[idx[done], k[done]] = True
            out.rate_uk_bps[idx], out.bits[idx] = rates[:, 1], bits
            out.completed_user[idx] = np.where(done, k, -1)
        out.done[active] = self.served[active].all(axis=1)


def _fading(rngs: list, idx: np.ndarray, link_los: np.ndarray, radio) -> np.ndarray:
    """(S, 2) fading powers of the served missions' two links, each from its own rng.

    ``skytwin.radio.fading.fading_power``'s draw (one (2, 2) normal draw a served slot)
    per mission, the powers then computed for all at once (the same elementwise maths).
    """
    if not radio.fading:
        return np.ones(link_los.shape)
    g = np.stack([rngs[i].standard_normal((2, 2)) for i in idx.tolist()], axis=1)  # (2, S, 2)
    rician = _rician_from_normals(g, 10.0 ** (radio.rician_k_db / 10.0))
    return np.where(link_los, rician, 0.5 * (g[0] ** 2 + g[1] ** 2))


def _world_params(cfg: Config) -> np.ndarray:
    """The slot's constants as one float array (indices named in ``_fly_kernel``)."""
    uav, area = cfg.uav, cfg.area
    return np.array(
        [
            uav.v_max_mps, cfg.slot.slot_s, uav.clearance_m,
            area.size_x_m, area.size_y_m, uav.z_min_m, uav.z_max_m, area.height_m,
            area.cell_x_m, area.cell_y_m,
            radius_per_altitude(cfg.radio.beta_sen_rad, cfg.radio.footprint),
            radius_per_altitude(cfg.radio.beta_com_rad, cfg.radio.footprint),
            1.0 / math.cos(cfg.radio.beta_com_rad),
            1.0 if uav.boundary == "clamp" else 0.0,
            *cfg.radio.bs_m,
        ]
    )  # fmt: skip


@njit(cache=True)
def _targets(schedule, served):  # pragma: no cover - compiled
    """(N,) the first unserved GU of each schedule (-1 when none)."""
    n, k = schedule.shape
    out = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        for j in range(k):
            if not served[i, schedule[i, j]]:
                out[i] = schedule[i, j]
                break
    return out


@njit(cache=True, inline="always")
def _choose_user(i, x, y, z, target, schedule, served, users, reach):  # pragma: no cover
    """``Simulator._choose_user``: the target if inside the cone, else the nearest; -1."""
    if target >= 0:
        u = users[i, target]
        if dist3(x, y, z, u[0], u[1], u[2]) <= reach:
            return target
    best, best_d = -1, np.inf
    for j in range(schedule.shape[1]):
        k = schedule[i, j]
        if served[i, k]:
            continue
        u = users[i, k]
        d = dist3(x, y, z, u[0], u[1], u[2])
        if d <= reach and (d < best_d or (d == best_d and k < best)):
            best, best_d = k, d
    return best


@njit(cache=True)
def _fly_kernel(
    active, actions, prm, mode, pos, sensed_at, t, served, schedule, users,
    bmin, bmax, nboxes, known, known_h, true_h, snapshot, snap_box, covered,
    cx, cy, ex, ey, averted_total, crashes_total, clamped_total, path_m,
    o_speed, o_averted, o_crash, o_clamped, o_target, o_before, o_after, o_served,
    o_revealed, o_covered, o_los, o_dist_bs, o_dist_user,
):  # pragma: no cover - compiled  # fmt: skip
    """Steps 2-7 (up to the rates) of ``Simulator.step`` for every active mission.

    prm: v_max 0, slot_s 1, clearance 2, size_x 3, size_y 4, z_min 5, z_max 6, area
    height 7, cell_x 8, cell_y 9, sensing and communication radius per metre of altitude
    10, 11, 1 / cos beta_com 12,
    clamp 13, BS x y z 14-16.
    """
    for i in range(active.shape[0]):
        if not active[i]:
            continue
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        a0, a1, a2 = actions[i, 0], actions[i, 1], actions[i, 2]
        qx, qy, qz, speed, clamped = end_point(px, py, pz, a0, a1, a2, prm)
        clamped_total[i] += clamped
        t[i] += 1
        target = -1
        for j in range(schedule.shape[1]):
            if not served[i, schedule[i, j]]:
                target = schedule[i, j]
                break
        averted = leaves_area(qx, qy, qz, prm) or hits_known(
            px, py, pz, qx, qy, qz, known_h[i], known[i], snapshot[i], mode, ex, ey, prm, prm[2]
        )
        crash = False
        if averted:
            averted_total[i] += 1
        elif _boxes_hit(px, py, pz, qx, qy, qz, bmin[i], bmax[i], nboxes[i], prm[2]):
            crashes_total[i] += 1
            crash = True
        else:
            path_m[i] += dist3(px, py, pz, qx, qy, qz)
            pos[i, 0], pos[i, 1], pos[i, 2] = qx, qy, qz
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        revealed = new_covered = 0
        if not (sensed_at[i, 0] == x and sensed_at[i, 1] == y and sensed_at[i, 2] == z):
            sensed_at[i, 0], sensed_at[i, 1], sensed_at[i, 2] = x, y, z
            revealed, new_covered = _sense_cover_kernel(
                known[i], known_h[i], true_h[i], snapshot[i], covered[i], snap_box[i],
                cx, cy, prm[8], prm[9], x, y, z * prm[10], z * prm[11],
            )  # fmt: skip
        k = _choose_user(i, x, y, z, target, schedule, served, users, z * prm[12])
        o_speed[i], o_averted[i], o_crash[i], o_clamped[i] = speed, averted, crash, clamped
        o_target[i], o_served[i] = target, k
        o_revealed[i], o_covered[i] = revealed, new_covered
        o_before[i], o_after[i] = np.nan, np.nan
        if target >= 0:
            u = users[i, target]
            o_before[i] = dist3(px, py, pz, u[0], u[1], u[2])
            o_after[i] = dist3(x, y, z, u[0], u[1], u[2])
        if k >= 0:
            u = users[i, k]
            o_los[i] = not _boxes_hit(x, y, z, u[0], u[1], u[2], bmin[i], bmax[i], nboxes[i], 0.0)
            o_dist_bs[i] = dist3(x, y, z, prm[14], prm[15], prm[16])
            o_dist_user[i] = dist3(x, y, z, u[0], u[1], u[2])
