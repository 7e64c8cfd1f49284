"""The digital twin's map: what the UAV's sensing has revealed, and where it has served.

``TwinMap`` keeps three (m, n) arrays (docs/design.md section 2):
    known           cells revealed so far this episode (the twin map);
    known_height_m  their TRUE heights (tallest building overlapping the cell, 0 if none),
                    0 on cells not yet known;
    snapshot        the cells in the footprint of the most recent sensing, whether or not
                    they were known before (the "without DT" view: only real-time sensing).
``CoverageMap`` keeps the cells ever covered by the communication footprint.

Both update a small window around the UAV per slot, never the whole grid.
``sense_and_cover`` does a slot's sensing and coverage in one compiled pass (numba); it
gives exactly what ``TwinMap.sense`` followed by ``CoverageMap.cover`` give (a test holds
them equal) at a tenth of the cost: numpy's per-call overhead dominates on windows of a
few hundred cells.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numba import njit

from skytwin.twin.footprint import Grid, Window, centre_range


class TwinMap:
    """The twin map and the latest snapshot, revealed from a ground-truth height map.

    Args:
        grid: the cell geometry.
        true_height_m: (m, n) ground-truth heights [m]; read only where sensing reveals.
    """

    exact: ClassVar[bool] = True
    """The map is the true city wherever it has looked (a perfect sensor)."""
    looks_every_slot: ClassVar[bool] = False
    """False: a UAV that has not moved sees nothing new, so the simulator skips the look."""
    metric_keys: ClassVar[tuple[str, ...]] = ()
    """The per-mission numbers :meth:`metrics` reports (none for the perfect twin)."""

    def __init__(self, grid: Grid, true_height_m: np.ndarray) -> None:
        shape = (grid.m, grid.n)
        true_height_m = np.asarray(true_height_m, dtype=float)
        if true_height_m.shape != shape:
            raise ValueError(f"true_height_m has shape {true_height_m.shape}; expected {shape}")
        self.grid = grid
        self._true_height_m = true_height_m
        self.known = np.zeros(shape, dtype=bool)
        self.known_height_m = np.zeros(shape)
        self.snapshot = np.zeros(shape, dtype=bool)
        self._snapshot_box = np.zeros(4, dtype=np.int64)  # window of the snapshot: i0 i1 j0 j1

    def sense(self, x_m: float, y_m: float, radius_m: float) -> int:
        """Reveal every cell whose centre lies within ``radius_m`` of (x, y).

        The snapshot becomes exactly this footprint; known cells get their true heights.

        Returns:
            The number of cells newly added to the twin map.
        """
        return self.reveal(*self.grid.disk_window(x_m, y_m, radius_m))

    def look(
        self,
        uav_m: tuple[float, float, float],
        r_sen_m: float,
        r_com_m: float,
        coverage: CoverageMap,
    ) -> tuple[int, int]:
        """One slot's sensing from ``uav_m`` and its communication footprint on ``coverage``.

        The one call the simulator makes (step 6); each twin class senses its own way.

        Returns:
            ``(revealed, covered)``: cells newly added to the twin map and newly covered.
        """
        return sense_and_cover(self, coverage, uav_m[0], uav_m[1], r_sen_m, r_com_m)

    def metrics(self, true_height_m: np.ndarray, spurious_vetoes: int) -> dict[str, Any]:
        """This twin's own per-mission numbers (``metric_keys``); the perfect twin has none."""
        return {}

    def reveal(self, window: Window, mask: np.ndarray) -> int:
        """Reveal the cells of ``mask`` on ``window`` (a footprint cut from any window).

        Returns:
            The number of cells newly added to the twin map.
        """
        i0, i1, j0, j1 = self._snapshot_box.tolist()
        self.snapshot[i0:i1, j0:j1] = False
        self.snapshot[window] = mask
        self._snapshot_box[:] = (window[0].start, window[0].stop, window[1].start, window[1].stop)
        known = self.known[window]
        new = np.count_nonzero(mask > known)  # mask & ~known in one pass
        known |= mask
        np.copyto(self.known_height_m[window], self._true_height_m[window], where=mask)
        return int(new)

    def snapshot_height_m(self) -> np.ndarray:
        """(m, n) known heights on snapshot cells only, 0 elsewhere."""
        return np.where(self.snapshot, self.known_height_m, 0.0)

    @property
    def snapshot_source_m(self) -> np.ndarray:
        """Heights the ``snapshot`` mode reads on snapshot cells (perfect: the known ones)."""
        return self.known_height_m


class TruthView:
    """The true city seen through the twin's views: everything known, exactly.

    A shield asked about this view answers for the real buildings with its own geometry,
    so a move it cancels on the twin but not here was cancelled for an obstacle that is
    not there (a spurious veto).
    """

    def __init__(self, true_height_m: np.ndarray) -> None:
        self.known_height_m = self.snapshot_source_m = true_height_m
        self.known = self.snapshot = np.ones(true_height_m.shape, dtype=bool)


class CoverageMap:
    """Cells ever covered by the communication footprint this episode.

    Args:
        grid: the cell geometry.
    """

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self.covered = np.zeros((grid.m, grid.n), dtype=bool)

    def cover(self, x_m: float, y_m: float, radius_m: float) -> int:
        """Mark the footprint of ``radius_m`` around (x, y); return how many cells are new."""
        return self.mark(*self.grid.disk_window(x_m, y_m, radius_m))

    def mark(self, window: Window, mask: np.ndarray) -> int:
        """Mark the cells of ``mask`` on ``window`` as covered; return how many are new."""
        covered = self.covered[window]
        new = np.count_nonzero(mask > covered)
        covered |= mask
        return int(new)


def sense_and_cover(
    twin: TwinMap, coverage: CoverageMap, x_m: float, y_m: float, r_sen_m: float, r_com_m: float
) -> tuple[int, int]:
    """One slot's ``twin.sense(x, y, r_sen)`` and ``coverage.cover(x, y, r_com)`` in one pass.

    Returns:
        ``(revealed, covered)``: cells newly added to the twin map and newly covered.
    """
    g = twin.grid
    revealed, covered = _sense_cover_kernel(
        twin.known, twin.known_height_m, twin._true_height_m, twin.snapshot, coverage.covered,
        twin._snapshot_box, g.centres_x_m, g.centres_y_m, g.cell_x_m, g.cell_y_m,
        float(x_m), float(y_m), float(r_sen_m), float(r_com_m),
    )  # fmt: skip
    return int(revealed), int(covered)


@njit(cache=True)
def _sense_cover_kernel(
    known, known_h, true_h, snapshot, covered, snap_box, cx, cy, cell_x, cell_y, x, y, rs, rc
):  # pragma: no cover - compiled
    """Clear the old snapshot, then reveal the disk of rs and cover the disk of rc."""
    snapshot[snap_box[0] : snap_box[1], snap_box[2] : snap_box[3]] = False
    r = max(rs, rc)
    i0, i1 = centre_range(x, r, cell_x, known.shape[0])
    j0, j1 = centre_range(y, r, cell_y, known.shape[1])
    rs2, rc2 = rs * rs, rc * rc
    new_known = new_covered = 0
    for i in range(i0, i1):
        dx = cx[i] - x
        dx2 = dx * dx
        for j in range(j0, j1):
            dy = cy[j] - y
            d2 = dx2 + dy * dy
            if d2 <= rc2 and not covered[i, j]:
                covered[i, j] = True
                new_covered += 1
            if d2 <= rs2:
                snapshot[i, j] = True
                if not known[i, j]:
                    known[i, j] = True
                    known_h[i, j] = true_h[i, j]
                    new_known += 1
    snap_box[0], snap_box[1], snap_box[2], snap_box[3] = i0, i1, j0, j1
    return new_known, new_covered
