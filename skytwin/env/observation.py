"""The state s^t = [S1, S2] (docs/design.md section 3, the paper's section IV-B).

Both channels are float32 (m, n) maps over the state grid (cells indexed ``[ix, iy]``,
cell centres at ``((ix + 0.5) * cell_x_m, (iy + 0.5) * cell_y_m)``), scaled, then
clipped, into [-1, 1]:

- S1 = clip(APF + disk_com, -1, 1). The APF sums, over the *unserved* GUs,
  ``mu_k * (d - J_dp)`` for cells whose centre lies within horizontal distance
  ``d <= J_dp`` of GU k (else 0), divided by ``K * J_dp``; ``mu_k = K`` for the first GU
  in the schedule, ``K - 1`` for the next, and so on. ``disk_com`` has the value
  ``z / z_max`` on cells whose centre lies within the communication footprint (radius
  ``z * tan(beta_com)``) around the UAV, 0 elsewhere.
- S2 = known building heights / area height on cells with a height > 0; elsewhere the
  sensing-footprint disk (radius ``z * tan(beta_sen)``, value ``z / z_max``). Buildings
  are drawn over the disk, so no obstacle is hidden.

Choice where docs/design.md is silent: the paper draws the UAV circle with the value
``z``; we scale it by ``z_max`` so that it lies in [0, 1] like the other entries.

Speed: each GU's APF patch is computed once per episode (:meth:`ObservationBuilder.reset`),
the APF base is rebuilt only when the set of served GUs changes, and each step is one
compiled (numba) pass: copy the bases, then draw the disks in a small window around
the UAV.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skytwin.config import Config
from skytwin.twin.footprint import grid_of, radius_per_altitude

_Window = tuple[slice, slice]


def cell_centres_m(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre coordinates of the state grid: ((m,) x [m], (n,) y [m])."""
    grid = grid_of(cfg.area)
    return grid.centres_x_m, grid.centres_y_m


def apf_weights(schedule: np.ndarray) -> np.ndarray:
    """Attractive strengths mu_k: (K,) float, K for schedule[0], K-1 for schedule[1], ...

    Args:
        schedule: (K,) permutation of range(K), the visiting order.
    """
    order = np.asarray(schedule, dtype=int)
    k = len(order)
    mu = np.empty(k, dtype=float)
    mu[order] = np.arange(k, 0, -1, dtype=float)
    return mu


def disk_full(cfg: Config, centre_m: np.ndarray, radius_m: float) -> np.ndarray:
    """(m, n) bool: cells whose centre lies within ``radius_m`` of ``centre_m``."""
    grid = grid_of(cfg.area)
    out = np.zeros((grid.m, grid.n), dtype=bool)
    win, mask = grid.disk_window(float(centre_m[0]), float(centre_m[1]), radius_m)
    out[win] = mask
    return out


def apf_patches(
    cfg: Config, users_m: np.ndarray, schedule: np.ndarray
) -> list[tuple[_Window, np.ndarray]]:
    """Each GU's scaled APF patch: K pairs (window, (w_x, w_y) float values <= 0).

    Value ``mu_k * (d - J_dp) / (K * J_dp)`` where the cell centre is within ``J_dp``
    of GU k horizontally, else 0.
    """
    grid = grid_of(cfg.area)
    j_dp = cfg.reward.apf_range_m
    users = np.asarray(users_m, dtype=float).reshape(-1, 3)
    mu = apf_weights(schedule)
    scale = 1.0 / (len(users) * j_dp)
    patches = []
    for k, pos in enumerate(users):
        win, d2 = grid.distance2_window(float(pos[0]), float(pos[1]), j_dp)
        d = np.sqrt(d2)
        values = np.where(d <= j_dp, mu[k] * (d - j_dp) * scale, 0.0)
        patches.append((win, values))
    return patches


def apf_map(cfg: Config, patches: list, served: np.ndarray) -> np.ndarray:
    """(m, n) float64 unclipped APF summed over the unserved GUs' patches."""
    base = np.zeros((cfg.area.grid_m, cfg.area.grid_n))
    for k, (win, values) in enumerate(patches):
        if not served[k]:
            base[win] += values
    return base


class ObservationBuilder:
    """Fast renderer of s^t for one episode (see the module docstring).

    Example:
        >>> builder = ObservationBuilder(cfg)
        >>> builder.reset(scene.users_m, schedule)
        >>> obs = builder.build(position_m, served, height_m)  # (2, m, n) float32
    """

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.shape = (cfg.area.grid_m, cfg.area.grid_n)
        self.grid = grid_of(cfg.area)
        self.com_per_m = radius_per_altitude(cfg.radio.beta_com_rad, cfg.radio.footprint)
        self.sen_per_m = radius_per_altitude(cfg.radio.beta_sen_rad, cfg.radio.footprint)
        self.inv_height = 1.0 / cfg.area.height_m
        self.inv_z_max = 1.0 / cfg.uav.z_max_m
        self._patches: list = []
        self._served_key = b""
        self._base = np.zeros(self.shape)
        self._base_clipped = np.zeros(self.shape, dtype=np.float32)
        self._clip_s2 = True

    def reset(self, users_m: np.ndarray, schedule: np.ndarray, tallest_m: float = math.inf) -> None:
        """Precompute the GUs' APF patches for a new episode; every GU unserved.

        Args:
            users_m: (K, 3) GU positions [m].
            schedule: (K,) visiting order.
            tallest_m: an upper bound on any height ``build`` will see [m]; when it is at
                most the area height, S2 skips its (then idle) clipping.
        """
        self._patches = apf_patches(self.cfg, users_m, schedule)
        self._set_served(np.zeros(len(self._patches), dtype=bool))
        self._clip_s2 = not tallest_m <= self.cfg.area.height_m

    def _set_served(self, served: np.ndarray) -> None:
        served = np.array(served, dtype=bool)
        self._served_key = served.tobytes()
        self._base = apf_map(self.cfg, self._patches, served)
        self._base_clipped = np.clip(self._base, -1.0, 1.0).astype(np.float32)

    def build(self, position_m: np.ndarray, served: np.ndarray, height_m: np.ndarray) -> np.ndarray:
        """The state s^t.

        Args:
            position_m: (3,) UAV position [m].
            served: (K,) bool, GUs already served.
            height_m: (m, n) building heights the state sees [m] (0 = none or unknown).

        Returns:
            (2, m, n) float32 in [-1, 1].
        """
        if served.tobytes() != self._served_key:
            self._set_served(served)
        x, y, z = np.asarray(position_m, dtype=float).tolist()
        r_com, r_sen = z * self.com_per_m, z * self.sen_per_m
        wx, wy = self.grid.centre_window(x, y, max(r_com, r_sen))
        obs = np.empty((2, *self.shape), dtype=np.float32)
        xs, ys = self.grid.centres_x_m, self.grid.centres_y_m
        _fill_state(
            obs, self._base, self._base_clipped, height_m, xs, ys,
            (wx.start, wx.stop, wy.start, wy.stop),
            (x, y, r_com * r_com, r_sen * r_sen, z * self.inv_z_max, self.inv_height),
            self._clip_s2,
        )  # fmt: skip
        return obs


@njit(cache=True)
def _fill_state(obs, base, base_clipped, height, xs, ys, window, params, clip_s2):  # noqa: D103
    # One compiled pass (numpy's per-call overhead dominated the windowed version):
    # S1 = clip(APF) everywhere, then clip(APF + value) on the communication disk;
    # S2 = height / area height (capped at 1 if needed), then value on the free cells of
    # the sensing disk. Disk membership: squared centre distance <= radius^2.
    i0, i1, j0, j1 = window
    x, y, r_com2, r_sen2, value, inv_height = params
    m, n = base.shape
    for i in range(m):
        for j in range(n):
            obs[0, i, j] = base_clipped[i, j]
            h = height[i, j] * inv_height
            obs[1, i, j] = min(h, 1.0) if clip_s2 else h
    for i in range(i0, i1):
        dx2 = (xs[i] - x) ** 2
        for j in range(j0, j1):
            d2 = dx2 + (ys[j] - y) ** 2
            if d2 <= r_com2:
                obs[0, i, j] = min(max(base[i, j] + value, -1.0), 1.0)
            if d2 <= r_sen2 and height[i, j] <= 0.0:
                obs[1, i, j] = value
