"""The states of N missions at once: the paper's maps and the ego vectors, over the batch.

:class:`BatchMaps` is ``skytwin.env.observation.ObservationBuilder`` for N missions.
It keeps the (N, 2, m, n) state between slots and redraws only what a slot can change:
each mission's previous disk window is restored from the APF base and the heights, then
the new window is drawn (a mission whose set of served GUs changed gets its APF base
rebuilt and its whole S1 redrawn). The heights the state reads change only inside the
old and the new sensing footprints (the latest snapshot, or the cells sensed this slot),
both inside those windows, so the kept state is the one the single builder draws in full.
The values are the single builder's expressions, cell for cell.

:func:`ego_states` is ``skytwin.env.ego_state``'s vector (with its ``ego-link``,
``ego-near`` and ``ego-seen`` parts) for every mission, in one compiled pass.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skytwin.config import Config
from skytwin.env.batch_geometry import SNAPSHOT
from skytwin.env.batch_world import BatchWorld
from skytwin.env.ego_state import (
    HALF_WINDOW_CELLS,
    HEIGHT_SCALE_M,
    N_SCALARS,
    NEAR_SCALE_M,
    RATE_SCALE_BPS,
    STUCK_CAP,
    ego_dim,
)
from skytwin.env.observation import apf_map, apf_patches
from skytwin.twin.footprint import centre_range, radius_per_altitude


class BatchMaps:
    """The paper's state s^t = [S1, S2] of N missions, kept up to date (module docstring).

    Args:
        cfg: the configuration.
        num_envs: N.
    """

    def __init__(self, cfg: Config, num_envs: int) -> None:
        self.cfg = cfg
        m, n = cfg.area.grid_m, cfg.area.grid_n
        self.obs = np.zeros((num_envs, 2, m, n), dtype=np.float32)
        self._base = np.zeros((num_envs, m, n))
        self._base_clipped = np.zeros((num_envs, m, n), dtype=np.float32)
        self._patches: list[list] = [[] for _ in range(num_envs)]
        self._served = np.zeros((num_envs, cfg.mission.n_users), bool)
        self._window = np.zeros((num_envs, 4), dtype=np.int64)
        self._full = np.ones(num_envs, bool)
        self._params = np.array(
            [
                radius_per_altitude(cfg.radio.beta_com_rad, cfg.radio.footprint),
                radius_per_altitude(cfg.radio.beta_sen_rad, cfg.radio.footprint),
                1.0 / cfg.uav.z_max_m, 1.0 / cfg.area.height_m, cfg.area.cell_x_m,
                cfg.area.cell_y_m,
            ]
        )  # fmt: skip

    def reset(self, i: int, world: BatchWorld) -> None:
        """A new episode of mission ``i``: its GUs' APF patches, all unserved."""
        self._patches[i] = apf_patches(self.cfg, world.users_m[i], world.schedule[i])
        self._set_base(i, world.served[i])

    def _set_base(self, i: int, served: np.ndarray) -> None:
        self._served[i] = served
        self._base[i] = apf_map(self.cfg, self._patches[i], served)
        self._base_clipped[i] = np.clip(self._base[i], -1.0, 1.0)
        self._full[i] = True

    def update(self, world: BatchWorld, envs: np.ndarray) -> np.ndarray:
        """Redraw the state of missions ``envs`` (indices) for their current slot.

        Returns:
            The (N, 2, m, n) float32 state array (kept: the next update rewrites it).
        """
        changed = envs[np.any(world.served[envs] != self._served[envs], axis=1)]
        for i in changed.tolist():
            self._set_base(i, world.served[i])
        g = world.grid
        _draw_maps(
            self.obs, self._base, self._base_clipped, world.known_height_m, world.snapshot,
            world.mode == SNAPSHOT, g.centres_x_m, g.centres_y_m, envs, self._full,
            self._window, world.pos_m, self._params,
        )  # fmt: skip
        return self.obs


@njit(cache=True)
def _draw_maps(
    obs, base, base_clipped, known_h, snapshot, snap_mode, xs, ys, envs, full, window, pos, prm
):  # pragma: no cover - compiled
    """Restore each mission's old window (or its whole map), then draw the new disks.

    Off the disks S1 = clip(APF), S2 = height / area height (capped at 1); on them the
    expressions of ``observation._fill_state``: squared centre distance against the
    squared radii, ``clip(APF + z / z_max)`` on the communication disk, ``z / z_max`` on
    the free cells of the sensing disk.
    """
    com_per_m, sen_per_m, inv_z_max, inv_height, cell_x, cell_y = prm
    m, n = base.shape[1], base.shape[2]
    for e in range(envs.shape[0]):
        i = envs[e]
        s1, s2, apf, apf_clipped = obs[i, 0], obs[i, 1], base[i], base_clipped[i]
        heights, snap = known_h[i], snapshot[i]
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        r_com, r_sen = z * com_per_m, z * sen_per_m
        r = max(r_com, r_sen)
        i0, i1 = centre_range(x, r, cell_x, m)
        j0, j1 = centre_range(y, r, cell_y, n)
        a0, a1, b0, b1 = 0, m, 0, n
        if not full[i]:
            a0, a1, b0, b1 = window[i, 0], window[i, 1], window[i, 2], window[i, 3]
        for a in range(a0, a1):  # the old window (the part the new one redraws is skipped)
            inside = i0 <= a < i1
            for b in range(b0, b1):
                if inside and j0 <= b < j1:
                    continue
                h = heights[a, b] if (not snap_mode or snap[a, b]) else 0.0
                s1[a, b] = apf_clipped[a, b]
                s2[a, b] = min(h * inv_height, 1.0)
        full[i] = False
        window[i, 0], window[i, 1], window[i, 2], window[i, 3] = i0, i1, j0, j1
        r_com2, r_sen2, value = r_com * r_com, r_sen * r_sen, z * inv_z_max
        for a in range(i0, i1):
            dx2 = (xs[a] - x) ** 2
            for b in range(j0, j1):
                d2 = dx2 + (ys[b] - y) ** 2
                h = heights[a, b] if (not snap_mode or snap[a, b]) else 0.0
                if d2 <= r_com2:
                    s1[a, b] = min(max(apf[a, b] + value, -1.0), 1.0)
                else:
                    s1[a, b] = apf_clipped[a, b]
                if d2 <= r_sen2 and h <= 0.0:
                    s2[a, b] = value
                else:
                    s2[a, b] = min(h * inv_height, 1.0)


# the ego vectors ------------------------------------------------------------------------
def ego_states(
    world: BatchWorld,
    envs: np.ndarray,
    memory: np.ndarray,
    out: np.ndarray,
    parts: tuple[bool, bool, bool],
    last: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Write the ego vectors of missions ``envs`` into rows of ``out`` (N, ego_dim).

    Args:
        world: the missions.
        envs: mission indices.
        memory: (N, 5) memory entries (``ego_state.memory_entries``).
        out: (N, D) float32, D = ``ego_dim(link, near)``.
        parts: (link, near, seen), as :class:`skytwin.env.ego_state.EgoWrapper`'s.
        last: last slot's (served_user, rate_uk_bps, target_user) per mission (-1
            served at the start of an episode).
    """
    link, near, seen = parts
    cfg = world.cfg
    size = np.array([cfg.area.size_x_m, cfg.area.size_y_m])
    prm = np.array(
        [
            size[0], size[1], float(np.hypot(*size)), cfg.uav.z_max_m, cfg.area.cell_x_m,
            cfg.area.cell_y_m, cfg.mission.data_mbit * 1e6,
        ]
    )  # fmt: skip
    assert out.shape[1] == ego_dim(link, near)
    _ego_kernel(
        out, envs, world.pos_m, world.users_m, world.schedule, world.served,
        world.delivered_bit, world.known_height_m, world.known, world.snapshot,
        world.mode == SNAPSHOT, memory, last[0], last[1], last[2], link, near, seen, prm,
    )  # fmt: skip


@njit(cache=True)
def _ego_kernel(
    out, envs, pos, users, schedule, served, delivered, known_h, known, snapshot, snap_mode,
    memory, last_served, last_rate, last_target, link, near, seen, prm,
):  # pragma: no cover - compiled  # fmt: skip
    """``ego_vector`` (+ ``link_entries``, ``near_entries``) for every mission of ``envs``."""
    sx, sy, diag, z_max, cell_x, cell_y, need = prm
    w = HALF_WINDOW_CELLS
    m, n = known_h.shape[1], known_h.shape[2]
    k_users = schedule.shape[1]
    for e in range(envs.shape[0]):
        i = envs[e]
        row = out[i]
        row[:] = 0.0
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        k0, k1, n_served = -1, -1, 0
        for j in range(k_users):
            k = schedule[i, j]
            if served[i, k]:
                n_served += 1
            elif k0 < 0:
                k0 = k
            elif k1 < 0:
                k1 = k
        if k0 >= 0:
            dx, dy = users[i, k0, 0] - x, users[i, k0, 1] - y
            row[0], row[1] = min(max(dx / sx, -1.0), 1.0), min(max(dy / sy, -1.0), 1.0)
            row[2] = math.hypot(dx, dy) / diag
        if k1 >= 0:
            dx, dy = users[i, k1, 0] - x, users[i, k1, 1] - y
            row[3], row[4] = min(max(dx / sx, -1.0), 1.0), min(max(dy / sy, -1.0), 1.0)
        row[5], row[6] = 2.0 * x / sx - 1.0, 2.0 * y / sy - 1.0
        row[7] = 2.0 * z / z_max - 1.0
        row[8] = 2.0 * (n_served / k_users) - 1.0
        row[9] = 1.0 if k0 >= 0 else -1.0
        for c in range(5):
            row[10 + c] = memory[i, c]
        ix = min(max(int(math.floor(x / cell_x)), 0), m - 1)
        iy = min(max(int(math.floor(y / cell_y)), 0), n - 1)
        col = N_SCALARS
        for a in range(ix - w, ix + w + 1):
            for b in range(iy - w, iy + w + 1):
                v = 1.0
                if 0 <= a < m and 0 <= b < n:
                    h = known_h[i, a, b] if (not snap_mode or snapshot[i, a, b]) else 0.0
                    v = min(max((h - z) / HEIGHT_SCALE_M, -1.0), 1.0)
                    if seen and not (snapshot[i, a, b] if snap_mode else known[i, a, b]):
                        v = 1.0
                row[col] = v
                col += 1
        if link:
            left = 0.0
            if k0 >= 0:
                left = max(need - delivered[i, k0], 0.0) / need
            rate, hit = -1.0, -1.0
            if last_served[i] >= 0:
                rate = 2.0 * min(last_rate[i] / RATE_SCALE_BPS, 1.0) - 1.0
                hit = 1.0 if last_served[i] == last_target[i] else -1.0
            row[col], row[col + 1], row[col + 2] = 2.0 * left - 1.0, rate, hit
            col += 3
        if near and k0 >= 0:
            dx, dy = users[i, k0, 0] - x, users[i, k0, 1] - y
            row[col] = min(max(dx / NEAR_SCALE_M, -1.0), 1.0)
            row[col + 1] = min(max(dy / NEAR_SCALE_M, -1.0), 1.0)
        for c in range(row.shape[0]):
            row[c] = min(max(row[c], -1.0), 1.0)


def memory_rows(
    blocked: np.ndarray, stuck: np.ndarray, actions: np.ndarray, envs: np.ndarray, memory
) -> None:
    """``ego_state.memory_entries`` for missions ``envs``, written into ``memory`` (N, 5)."""
    memory[envs, 0] = np.where(blocked[envs], 1.0, -1.0)
    memory[envs, 1] = np.minimum(stuck[envs], STUCK_CAP) / (STUCK_CAP / 2) - 1.0
    memory[envs, 2:] = np.clip(actions[envs], -1.0, 1.0)
