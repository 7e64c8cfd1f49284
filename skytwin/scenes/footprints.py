"""Building footprints of any shape as the world's boxes (docs/design.md section 8).

The world keeps its exact, fast box geometry (``skytwin.world.geometry``): a building
whose footprint is a polygon (with holes) becomes the union of the grid-aligned cells
of side ``cell_m`` that it overlaps with positive area, merged into few rectangles, all
of the building's height. So collision, LoS and sensing stay exact for that
representation, and the representation lies from the polygon by at most one cell:

* it contains the polygon (every point of the polygon lies in an overlapped cell);
* every point of it lies within one cell diagonal (``sqrt(2) * cell_m``) of the polygon
  (every kept cell meets the polygon).

A polygon that is an axis-aligned rectangle is kept as that exact box (a generated
city exported to a file and read back is the same city).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from skytwin.planning.paths import merge_cells


def polygon(outer_m: Sequence[Sequence[float]], holes_m: Sequence = ()) -> Polygon:
    """A shapely polygon from its outer ring and holes, each a list of (x, y) [m]."""
    return Polygon(outer_m, holes_m)


def is_rectangle(poly: Polygon) -> bool:
    """True for an axis-aligned rectangle without holes (it equals its bounding box)."""
    if poly.interiors:
        return False
    env = box(*poly.bounds)
    return env.area > 0 and math.isclose(poly.area, env.area, rel_tol=1e-12, abs_tol=1e-9)


def footprint_boxes(poly: Polygon, height_m: float, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The boxes of one building: the exact box of a rectangle, else its covering cells.

    Cells are ``[i * cell_m, (i + 1) * cell_m) x [j * cell_m, (j + 1) * cell_m)`` in
    the scene's frame; a cell is kept when its intersection with the polygon has
    positive area.

    Args:
        poly: the footprint (valid, positive area).
        height_m: the building's height [m] (> 0).
        cell_m: the cell side [m] (> 0).

    Returns:
        ``(box_min_m, box_max_m)``, each (B, 3) [m], z from 0 to the height.
    """
    if is_rectangle(poly):
        x0, y0, x1, y1 = poly.bounds
        return np.array([[x0, y0, 0.0]]), np.array([[x1, y1, float(height_m)]])
    x0, y0, x1, y1 = poly.bounds
    i0, j0 = math.floor(x0 / cell_m), math.floor(y0 / cell_m)
    i1, j1 = math.ceil(x1 / cell_m), math.ceil(y1 / cell_m)
    ii, jj = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1), indexing="ij")
    cells = shapely.box(ii * cell_m, jj * cell_m, (ii + 1) * cell_m, (jj + 1) * cell_m)
    overlap = shapely.area(shapely.intersection(cells, poly)) > 0.0
    heights = np.where(overlap, float(height_m), 0.0)
    return merge_cells(heights, cell_m, cell_m, (i0 * cell_m, j0 * cell_m))
