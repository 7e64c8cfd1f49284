"""The state grid and the UAV's circular footprints on it (sensing and communication).

Cell ``[ix, iy]`` covers x in [ix * cell_x, (ix + 1) * cell_x) and y likewise; its centre
is ((ix + 0.5) * cell_x, (iy + 0.5) * cell_y). A footprint of horizontal radius r around
(x, y) holds every cell whose centre lies within r: dx^2 + dy^2 <= r^2 (closed disk).
The sensing footprint has radius z tan(beta_sen), the communication footprint z tan(beta_com)
(docs/design.md sections 2 and 3).

Footprints are computed on a small window (the cells whose centre can lie in the disk),
so a slot touches a few hundred cells, never the whole m x n grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from skytwin.config import AreaConfig

Window = tuple[slice, slice]
"""(rows, cols) slices of the grid."""


@dataclass(frozen=True, eq=False)
class Grid:
    """Cell geometry of the m x n state grid, precomputed once per area.

    Attributes:
        m: cells along x.
        n: cells along y.
        cell_x_m: cell size along x [m].
        cell_y_m: cell size along y [m].
        centres_x_m: (m,) x of the cell centres [m].
        centres_y_m: (n,) y of the cell centres [m].
        edges_x_m: (m + 1,) x of the cell edges [m].
        edges_y_m: (n + 1,) y of the cell edges [m].
    """

    m: int
    n: int
    cell_x_m: float
    cell_y_m: float
    centres_x_m: np.ndarray
    centres_y_m: np.ndarray
    edges_x_m: np.ndarray
    edges_y_m: np.ndarray

    def disk_window(self, x_m: float, y_m: float, radius_m: float) -> tuple[Window, np.ndarray]:
        """The cells whose centre lies within ``radius_m`` of (x, y), on a small window.

        Returns:
            ``(window, mask)``: the window slices and its (w, h) bool mask; the window is
            empty (zero-size mask) when no cell centre can lie in the disk.
        """
        window, d2 = self.distance2_window(x_m, y_m, radius_m)
        return window, d2 <= radius_m * radius_m

    def distance2_window(
        self, x_m: float, y_m: float, radius_m: float
    ) -> tuple[Window, np.ndarray]:
        """Squared horizontal distances [m^2] from (x, y) to the cell centres of a window.

        The window holds every centre within ``radius_m`` (plus up to one cell of slack a
        side).

        Returns:
            ``(window, d2)`` with ``d2`` of the window's shape; ``d2 <= r * r`` is the
            footprint of any radius r <= radius_m on the same window.
        """
        i0, i1 = centre_range(x_m, radius_m, self.cell_x_m, self.m)
        j0, j1 = centre_range(y_m, radius_m, self.cell_y_m, self.n)
        dx = self.centres_x_m[i0:i1] - x_m
        dy = self.centres_y_m[j0:j1] - y_m
        return (slice(i0, i1), slice(j0, j1)), (dx * dx)[:, None] + dy * dy

    def centre_window(self, x_m: float, y_m: float, radius_m: float) -> Window:
        """The cells whose centre may lie within ``radius_m`` of (x, y) (1-cell slack)."""
        i0, i1 = centre_range(x_m, radius_m, self.cell_x_m, self.m)
        j0, j1 = centre_range(y_m, radius_m, self.cell_y_m, self.n)
        return slice(i0, i1), slice(j0, j1)

    def rect_window(self, lo_x_m: float, hi_x_m: float, lo_y_m: float, hi_y_m: float) -> Window:
        """The cells whose closed footprint meets the rectangle [lo_x, hi_x] x [lo_y, hi_y]."""
        i0, i1 = edge_range(lo_x_m, hi_x_m, self.cell_x_m, self.m)
        j0, j1 = edge_range(lo_y_m, hi_y_m, self.cell_y_m, self.n)
        return slice(i0, i1), slice(j0, j1)


@njit(cache=True)
def centre_range(c_m: float, r_m: float, cell_m: float, cells: int) -> tuple[int, int]:
    """Index range [i0, i1) of cells whose centre may lie in [c - r, c + r] (1-cell slack)."""
    i0 = max(0, math.floor((c_m - r_m) / cell_m - 0.5))
    i1 = min(cells, math.ceil((c_m + r_m) / cell_m - 0.5) + 1)
    return i0, max(i0, i1)


@njit(cache=True)
def edge_range(lo_m: float, hi_m: float, cell_m: float, cells: int) -> tuple[int, int]:
    """Index range [i0, i1) of closed cells [i, i + 1] * cell that meet [lo, hi]."""
    i0 = max(0, math.ceil(lo_m / cell_m - 1e-9) - 1)
    i1 = min(cells, math.floor(hi_m / cell_m + 1e-9) + 1)
    return i0, max(i0, i1)


@lru_cache(maxsize=16)
def grid_of(area: AreaConfig) -> Grid:
    """The (cached, read-only) cell geometry of an area's m x n grid."""
    cx, cy = area.cell_x_m, area.cell_y_m
    arrays = [
        (np.arange(area.grid_m) + 0.5) * cx,
        (np.arange(area.grid_n) + 0.5) * cy,
        np.arange(area.grid_m + 1) * cx,
        np.arange(area.grid_n + 1) * cy,
    ]
    for arr in arrays:
        arr.setflags(write=False)
    return Grid(area.grid_m, area.grid_n, cx, cy, *arrays)


def disk_mask(center_xy_m: np.ndarray, radius_m: float, area: AreaConfig) -> np.ndarray:
    """(m, n) bool: cells whose centre lies within horizontal ``radius_m`` of the centre.

    Args:
        center_xy_m: (2,) or (3,) centre [m]; only x and y are read.
        radius_m: horizontal radius [m], >= 0.
        area: the area and its grid.

    Raises:
        ValueError: for a negative or non-finite radius.
    """
    if not (math.isfinite(radius_m) and radius_m >= 0):
        raise ValueError(f"radius_m = {radius_m!r} must be a finite number >= 0")
    grid = grid_of(area)
    out = np.zeros((grid.m, grid.n), dtype=bool)
    window, mask = grid.disk_window(float(center_xy_m[0]), float(center_xy_m[1]), radius_m)
    out[window] = mask
    return out


def radius_per_altitude(beta_rad: float, footprint: str = "cone") -> float:
    """A footprint's horizontal radius per metre of altitude (``radio.footprint``).

    ``cone``: tan(beta), the ground footprint of the cone (ground points within the
    paper's range z / cos(beta) as a 3-D distance); ``disk``: 1 / cos(beta), the paper's
    d = z / cos(beta) read as a horizontal radius (its state section draws the circles so).
    """
    if footprint == "cone":
        return math.tan(beta_rad)
    if footprint == "disk":
        return 1.0 / math.cos(beta_rad)
    raise ValueError(f"footprint = {footprint!r} is unknown; allowed: cone, disk")


def sensing_radius_m(altitude_m: float, beta_sen_rad: float, footprint: str = "cone") -> float:
    """Horizontal radius of the sensing footprint [m] (z tan(beta_sen) for ``cone``)."""
    return altitude_m * radius_per_altitude(beta_sen_rad, footprint)


def comm_footprint_radius_m(
    altitude_m: float, beta_com_rad: float, footprint: str = "cone"
) -> float:
    """Horizontal radius of the communication footprint [m] (z tan(beta_com) for ``cone``)."""
    return altitude_m * radius_per_altitude(beta_com_rad, footprint)
