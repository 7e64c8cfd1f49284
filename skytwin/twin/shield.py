"""The DT safety shield (docs/design.md section 2, step 3) and fast exact segment tests.

The shield cancels a proposed move p -> p' when the segment leaves the area (x, y outside
[0, size], z outside [z_min, z_max]) or comes within the clearance of an obstacle that the
shield knows. Known cells with height h > 0 are boxes [x0, x1] x [y0, y1] x [0, h]; which
cells count depends on the mode:

    twin      every cell revealed so far (the twin map);
    snapshot  only the cells of the most recent sensing (no DT);
    strict    like twin, plus every cell not yet revealed as a box of height
              ``area.height_m`` (so no crash is possible by construction).

A UAV can find itself already within the clearance of a known obstacle: the cell was
revealed only after the UAV got there (cells are whole 10 m squares, so a cell can
reach up to 10 m closer than its building), or, with noisy echoes, a false alarm (a
ghost) is held occupied where the UAV flies. Step 3 of docs/design.md section 2 read
literally then vetoes every move from there, and the UAV hovers for the rest of the
episode (we saw it in evaluations). Our rule for that case (documented in the note
and in docs/concepts.md, "The twin and the shields"): the clearance for this move shrinks to the
UAV's current (L-infinity) distance to the nearest known box, less ``ESCAPE_TOL_M``,
so moves that do not come closer are allowed and moves that come closer are vetoed.
From inside known cells, the UAV's own position is free-space evidence for the cells
it stands in: the move may run inside them but must end outside every known cell, and
the other cells are checked as for a UAV outside them (the rule above). The own cells
waive nothing else: a ghost held in the UAV's cell beside a real building once let the
UAV out straight through the building, when a move from inside was checked only at its
end (regulated-heavy city 58 under noise, docs/results.md#noisy).
The crash test against the true city is untouched.

The shield never reads the true city. Speed: only the cells whose grown box can meet the
segment's bounding box are looked at (a few dozen), only those at least as tall as the
segment's lowest point minus the clearance become boxes, and the exact slab test
(``segments_hit_boxes``) runs only when such a box exists. The tallest believed height on
the window is found by a small compiled (numba) loop, the common case of a slot.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from skytwin.config import Config
from skytwin.twin.footprint import Grid, edge_range
from skytwin.twin.twinmap import TwinMap
from skytwin.world.geometry import segments_hit_boxes

SHIELD_MODES = ("twin", "snapshot", "strict")
"""The shield modes, see the module docstring."""

ESCAPE_TOL_M = 1e-6
"""How much closer than its current distance a UAV inside the clearance may not come [m]."""

_PYTHON_FILTER_MAX_BOXES = 32
"""Up to this many boxes the bounding-box prefilter is a plain Python loop (faster)."""

Point = Sequence[float]


class BoxIndex:
    """A fixed set of boxes with an exact segment test behind a bounding-box prefilter.

    Args:
        box_min_m: (B, 3) lower corners [m].
        box_max_m: (B, 3) upper corners [m].
        clearance_m: margin added on every side of every box [m] (0 for LoS).
    """

    def __init__(self, box_min_m: np.ndarray, box_max_m: np.ndarray, clearance_m: float) -> None:
        self.box_min_m = np.asarray(box_min_m, dtype=float).reshape(-1, 3)
        self.box_max_m = np.asarray(box_max_m, dtype=float).reshape(-1, 3)
        self.clearance_m = float(clearance_m)
        self._lo = self.box_min_m - self.clearance_m
        self._hi = self.box_max_m + self.clearance_m
        rows = zip(self._lo.tolist(), self._hi.tolist(), strict=True)
        self._rows = [tuple(lo) + tuple(hi) for lo, hi in rows]

    def candidates(self, p: Point, q: Point) -> list[int]:
        """Indices of the boxes whose grown box meets the bounding box of segment p-q."""
        lx, ly, lz = min(p[0], q[0]), min(p[1], q[1]), min(p[2], q[2])
        hx, hy, hz = max(p[0], q[0]), max(p[1], q[1]), max(p[2], q[2])
        if len(self._rows) > _PYTHON_FILTER_MAX_BOXES:
            seg_lo, seg_hi = np.array([lx, ly, lz]), np.array([hx, hy, hz])
            ok = np.all((self._lo <= seg_hi) & (self._hi >= seg_lo), axis=1)
            return np.flatnonzero(ok).tolist()
        return [
            b
            for b, (x0, y0, z0, x1, y1, z1) in enumerate(self._rows)
            if x0 <= hx and lx <= x1 and y0 <= hy and ly <= y1 and z0 <= hz and lz <= z1
        ]

    def segment_hits(self, p: Point, q: Point) -> bool:
        """True when segment p-q comes within the clearance of any box (exact slab test)."""
        cand = self.candidates(p, q)
        if not cand:
            return False
        hits = segments_hit_boxes(
            p, q, self.box_min_m[cand], self.box_max_m[cand], self.clearance_m
        )
        return bool(hits.any())


class Shield:
    """Vetoes unsafe moves using only what the twin knows (see module docstring).

    Args:
        cfg: the configuration (``area``, ``uav.z_min_m``, ``uav.z_max_m``, ``uav.clearance_m``).
        grid: the cell geometry of ``cfg.area``.
        mode: one of ``SHIELD_MODES``.

    Raises:
        ValueError: for an unknown mode.
    """

    def __init__(self, cfg: Config, grid: Grid, mode: str) -> None:
        if mode not in SHIELD_MODES:
            raise ValueError(f"shield_mode = {mode!r} is unknown; allowed {SHIELD_MODES}")
        self.mode = mode
        self.grid = grid
        self.clearance_m = cfg.uav.clearance_m
        self._bounds = (cfg.area.size_x_m, cfg.area.size_y_m, cfg.uav.z_min_m, cfg.uav.z_max_m)
        self._unknown_height_m = cfg.area.height_m
        self._mode_code = SHIELD_MODES.index(mode)

    def leaves_area(self, q: Point) -> bool:
        """True when point q lies outside [0, size_x] x [0, size_y] x [z_min, z_max]."""
        sx, sy, z_lo, z_hi = self._bounds
        return not (0.0 <= q[0] <= sx and 0.0 <= q[1] <= sy and z_lo <= q[2] <= z_hi)

    def averted(self, p: Point, q: Point, twin: TwinMap) -> bool:
        """True when the move p -> q must be cancelled.

        The area is convex and p lies inside it, so the segment leaves the area exactly
        when its end q does.
        """
        return self.leaves_area(q) or self.hits_known(p, q, twin)

    def hits_known(self, p: Point, q: Point, twin: TwinMap) -> bool:
        """True when segment p-q comes within the clearance of an obstacle the mode knows."""
        c = self.clearance_m
        g = self.grid
        floor_m = min(p[2], q[2]) - c  # a box lower than this cannot come within c
        heights_m = twin.snapshot_source_m if self.mode == "snapshot" else twin.known_height_m
        i0, i1, j0, j1, tallest = _window_max_height(
            heights_m, twin.known, twin.snapshot, self._mode_code,
            self._unknown_height_m, g.cell_x_m, g.cell_y_m,
            min(p[0], q[0]) - c, max(p[0], q[0]) + c, min(p[1], q[1]) - c, max(p[1], q[1]) + c,
        )  # fmt: skip
        if tallest <= 0.0 or tallest < floor_m:
            return False  # nothing tall enough: the common case
        window = (slice(i0, i1), slice(j0, j1))
        heights = self.window_heights_m(twin, window)
        tall = heights >= floor_m if floor_m > 0.0 else heights > 0.0
        ii, jj = np.nonzero(tall)
        ii += i0
        jj += j0
        lo = np.column_stack((g.edges_x_m[ii], g.edges_y_m[jj], np.zeros(len(ii))))
        hi = np.column_stack((g.edges_x_m[ii + 1], g.edges_y_m[jj + 1], heights[tall]))
        gap_p_m = linf_gap_m(p, lo, hi)
        own = gap_p_m <= 0.0  # the cells the UAV stands in (module docstring)
        if own.any():
            if linf_gap_m(q, lo, hi).min() <= 0.0:
                return True  # a move from inside must end outside every known cell
            lo, hi, gap_p_m = lo[~own], hi[~own], gap_p_m[~own]
            if not len(gap_p_m):
                return False
        nearest = float(gap_p_m.min())
        margin = c if nearest >= c else nearest - ESCAPE_TOL_M
        return bool(segments_hit_boxes(p, q, lo, hi, margin).any())

    def window_heights_m(self, twin: TwinMap, window: tuple[slice, slice]) -> np.ndarray:
        """Obstacle heights the mode believes in on a window (0 = no obstacle) [m]."""
        known_h = twin.known_height_m[window]
        if self.mode == "twin":
            return known_h
        if self.mode == "snapshot":
            return np.where(twin.snapshot[window], twin.snapshot_source_m[window], 0.0)
        return np.where(twin.known[window], known_h, self._unknown_height_m)


def linf_gap_m(point: Point, box_min_m: np.ndarray, box_max_m: np.ndarray) -> np.ndarray:
    """(B,) L-infinity distance from ``point`` to each box (<= 0 inside) [m].

    A box grown by c on every side holds exactly the points with gap <= c, which is
    the shield's "within the clearance".
    """
    pt = np.asarray(point, dtype=float)
    return np.maximum(box_min_m - pt, pt - box_max_m).max(axis=1)


@njit(cache=True)
def _window_max_height(
    known_h, known, snapshot, mode, unknown_h, cell_x, cell_y, lo_x, hi_x, lo_y, hi_y
):  # pragma: no cover - compiled
    """The cells meeting a rectangle and the tallest height a mode believes in there.

    Modes: 0 twin, 1 snapshot, 2 strict. Returns (i0, i1, j0, j1, height) with the
    window of the closed cells that meet [lo_x, hi_x] x [lo_y, hi_y].
    """
    i0, i1 = edge_range(lo_x, hi_x, cell_x, known.shape[0])
    j0, j1 = edge_range(lo_y, hi_y, cell_y, known.shape[1])
    best = 0.0
    for i in range(i0, i1):
        for j in range(j0, j1):
            if mode == 0 or (mode == 1 and snapshot[i, j]) or (mode == 2 and known[i, j]):
                h = known_h[i, j]
            elif mode == 2:
                h = unknown_h
            else:
                h = 0.0
            best = max(best, h)
    return i0, i1, j0, j1, best
