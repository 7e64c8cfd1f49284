"""A twin built from noisy ISAC echoes: a sensor with errors and an occupancy map.

``sensing.model = "isac"`` (docs/design.md section 11). Each slot the UAV's echo looks at
every cell of its sensing footprint once:

- an occupied cell (a building overlaps it) is detected with probability ``P_D``, a free
  one raises a false alarm with probability ``P_FA``;
- a detection carries a height (true height plus Gaussian error; a false alarm's height
  is uniform over the area's height) and a horizontal position (the cell centre plus a
  Gaussian error per axis), so it may land in a neighbouring cell; both standard
  deviations grow by ``1 + g * range / 100 m`` with the slant range when
  ``error_growth_per_100m = g > 0``.

:class:`OccupancyTwin` fuses the slots' detections per cell in log-odds, as OctoMap
does (Hornung et al., Autonomous Robots 2013): a cell observed with a detection adds
``l_hit = log(P_D / P_FA)``, one observed without adds ``l_miss = log((1 - P_D) / (1 -
P_FA))`` (the Bayes update of independent looks with these rates), clamped to
``[logit(p_min), logit(p_max)]``. ``P_D`` here is the chance a look reports a detection
*in the cell*: the sensor's rate times the chance its position error keeps a detection
of the cell's centre inside it (:func:`stay_probability`), so a displaced detection
counts as the miss it is for its own cell. A cell is *occupied* above ``occupied_probability``,
*free* below ``free_probability``, *uncertain* in between; its height is the mean of the
heights detected in it.

Neighbour support (``neighbour_support``, on by default). Two looks with one detection
are the same evidence for a building cell with one missed detection as for a free cell
with one false alarm (likelihood ratio 2.3 at the defaults), and such cells are a third
of the cells looked at twice, at the footprint's edge: a per-cell rule cannot hold both
recall and precision there. Buildings span several cells (footprints of 40 m and more
on 10 m cells) while false alarms fall on single cells, so a cell above the threshold is
held occupied only when it has ``ALONE_HITS`` detections itself or an 8-neighbour above
the threshold with ``SUPPORT_HITS``; otherwise it is uncertain (the ``strict`` shield
avoids it, the ``twin`` shield does not). A cell looked at once keeps its one detection
(the first echo of a building has no confirmed neighbour yet, and the shield must not
fly into it). The rule is off when ``P_FA = 0``: then every detection is certain.

It offers the views the shield, the state and the planners read
from :class:`skytwin.twin.twinmap.TwinMap`:

- ``known``: decided cells (occupied or free), so the ``strict`` shield treats unknown
  and uncertain cells as obstacles;
- ``known_height_m``: the height estimate on occupied cells, 0 elsewhere;
- ``snapshot`` and ``snapshot_source_m``: the current slot's footprint and detections
  only, which is all the ``snapshot`` ("without DT") mode reads.

With ``P_D = 1``, ``P_FA = 0`` and no errors, every look is certain and the map equals
the perfect twin cell for cell (a test holds them equal).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.ndimage import binary_dilation

from skytwin.config import Config, SensingConfig
from skytwin.twin.footprint import Grid
from skytwin.twin.twinmap import CoverageMap, TwinMap

ALONE_HITS = 3
"""Detections that hold a cell occupied without a neighbour's support."""
SUPPORT_HITS = 2
"""Detections an occupied neighbour needs to support a cell."""
_NEIGHBOURS = np.ones((3, 3), dtype=bool)
_NEIGHBOURS[1, 1] = False


def logit(p: float) -> float:
    """log(p / (1 - p)), +-inf at 1 and 0."""
    if p <= 0.0:
        return -math.inf
    if p >= 1.0:
        return math.inf
    return math.log(p / (1.0 - p))


def stay_probability(position_error_m: float, cell_x_m: float, cell_y_m: float) -> float:
    """The chance a detection of a cell's centre is reported inside that cell.

    (erf(c_x / (2 sqrt(2) sigma)) * erf(c_y / (2 sqrt(2) sigma)) for a N(0, sigma^2)
    error per axis; 1 without error.)
    """
    if position_error_m == 0.0:
        return 1.0
    s = 2.0 * math.sqrt(2.0) * position_error_m
    return math.erf(cell_x_m / s) * math.erf(cell_y_m / s)


def log_odds_steps(p_detect: float, p_false_alarm: float) -> tuple[float, float]:
    """(l_hit, l_miss): the log-odds a look with and without a detection adds."""
    hit = math.inf if p_false_alarm == 0.0 else math.log(p_detect / p_false_alarm)
    miss = -math.inf if p_detect == 1.0 else math.log((1 - p_detect) / (1 - p_false_alarm))
    return hit, miss


def detect(
    true_height_m: np.ndarray,
    centres_xy_m: np.ndarray,
    uav_m: tuple[float, float, float],
    sensing: SensingConfig,
    height_cap_m: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One slot's echoes from the footprint cells: which were detected, where, how high.

    Args:
        true_height_m: (n,) true heights of the looked-at cells (0 = free).
        centres_xy_m: (n, 2) their centres [m].
        uav_m: the UAV's position [m].
        sensing: the sensor's rates and errors.
        height_cap_m: the area's height; a false alarm's height is uniform below it.
        rng: the sensing draws.

    Returns:
        ``(detected, xy_m, height_m)``: (n,) bool, and for the detected cells only their
        (d, 2) reported positions and (d,) reported heights (> 0).
    """
    occupied = true_height_m > 0.0
    u = rng.random(true_height_m.shape[0])
    detected = np.where(
        occupied, u < sensing.detection_probability, u < sensing.false_alarm_probability
    )
    d = int(np.count_nonzero(detected))
    xy = centres_xy_m[detected]
    range_m = np.sqrt(((xy - np.asarray(uav_m[:2])) ** 2).sum(axis=1) + uav_m[2] ** 2)
    scale = 1.0 + sensing.error_growth_per_100m * range_m / 100.0
    heights = np.where(
        occupied[detected],
        true_height_m[detected] + sensing.height_error_m * scale * rng.standard_normal(d),
        rng.uniform(0.0, height_cap_m, d),
    )
    xy = xy + (sensing.position_error_m * scale)[:, None] * rng.standard_normal((d, 2))
    return detected, xy, np.clip(heights, 1e-3, height_cap_m)


class OccupancyTwin(TwinMap):
    """The twin as a log-odds occupancy grid fused from noisy detections (module docstring).

    Args:
        grid: the cell geometry.
        true_height_m: (m, n) ground-truth heights [m]; the sensor looks at them.
        sensing: the sensor and the map's thresholds.
        height_cap_m: the area's height [m].
        rng: the sensing draws (its own stream, so the fading draws stay as they are).
    """

    exact = False
    looks_every_slot = True  # every slot's echo is a new look, moved or not
    metric_keys = ("spurious_vetoes", "map_precision", "map_recall")

    def __init__(
        self,
        grid: Grid,
        true_height_m: np.ndarray,
        sensing: SensingConfig,
        height_cap_m: float,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(grid, true_height_m)
        shape = (grid.m, grid.n)
        self.sensing, self._cap_m, self._rng = sensing, height_cap_m, rng
        self.log_odds = np.zeros(shape)
        self.looks = np.zeros(shape, dtype=np.int32)
        self.hits = np.zeros(shape, dtype=np.int32)
        self.height_estimate_m = np.zeros(shape)
        self.detected_height_m = np.zeros(shape)
        stays = stay_probability(sensing.position_error_m, grid.cell_x_m, grid.cell_y_m)
        self.detect_in_cell_probability = sensing.detection_probability * stays
        self._hit, self._miss = log_odds_steps(
            self.detect_in_cell_probability, sensing.false_alarm_probability
        )
        self._lo, self._hi = (
            logit(sensing.clamp_min_probability),
            logit(sensing.clamp_max_probability),
        )
        self._occupied = logit(sensing.occupied_probability)
        self._free = logit(sensing.free_probability)
        self._support = sensing.neighbour_support and sensing.false_alarm_probability > 0
        self.uav_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def look(
        self,
        uav_m: tuple[float, float, float],
        r_sen_m: float,
        r_com_m: float,
        coverage: CoverageMap,
    ) -> tuple[int, int]:
        """One slot's echo from ``uav_m`` fused into the map, and the coverage marked."""
        self.uav_m = uav_m
        x, y = uav_m[0], uav_m[1]
        return self.sense(x, y, r_sen_m), coverage.cover(x, y, r_com_m)

    def metrics(self, true_height_m: np.ndarray, spurious_vetoes: int) -> dict[str, Any]:
        """Vetoes for obstacles that are not there, and the map's precision and recall."""
        precision, recall = map_quality(self, true_height_m)
        return {
            "spurious_vetoes": int(spurious_vetoes),
            "map_precision": precision,
            "map_recall": recall,
        }

    @property
    def snapshot_source_m(self) -> np.ndarray:
        """Heights the ``snapshot`` mode reads on snapshot cells: this slot's detections."""
        return self.detected_height_m

    def snapshot_height_m(self) -> np.ndarray:
        """(m, n) this slot's detected heights on snapshot cells, 0 elsewhere."""
        return np.where(self.snapshot, self.detected_height_m, 0.0)

    def occupied(self) -> np.ndarray:
        """(m, n) bool: cells above the occupied threshold (with neighbour support)."""
        above = self.log_odds > self._occupied
        if not self._support:
            return above
        supporting = binary_dilation(above & (self.hits >= SUPPORT_HITS), _NEIGHBOURS)
        return above & ((self.looks < 2) | (self.hits >= ALONE_HITS) | supporting)

    def reveal(self, window, mask: np.ndarray) -> int:
        """Look once at the footprint ``mask`` on ``window`` from ``self.uav_m``; fuse it.

        Returns:
            The number of cells that became decided (occupied or free) with this look.
        """
        g = self.grid
        ii, jj = np.nonzero(mask)
        ii = ii + window[0].start
        jj = jj + window[1].start
        centres = np.column_stack((g.centres_x_m[ii], g.centres_y_m[jj]))
        detected, xy, heights = detect(
            self._true_height_m[ii, jj], centres, self.uav_m, self.sensing, self._cap_m, self._rng
        )
        hx = np.clip((xy[:, 0] // g.cell_x_m).astype(np.int64), 0, g.m - 1)
        hy = np.clip((xy[:, 1] // g.cell_y_m).astype(np.int64), 0, g.n - 1)
        self._clear_snapshot()
        looked = np.zeros_like(self.snapshot)
        looked[ii, jj] = True
        looked[hx, hy] = True
        hit = np.zeros_like(looked)
        hit[hx, hy] = True
        np.maximum.at(self.detected_height_m, (hx, hy), heights)
        self._fuse_heights(hx, hy, heights)
        return self._fuse_looks(looked, hit)

    def _clear_snapshot(self) -> None:
        self.snapshot[:] = False
        self.detected_height_m[:] = 0.0

    def _fuse_heights(self, hx: np.ndarray, hy: np.ndarray, heights: np.ndarray) -> None:
        """Running mean of the heights detected per cell (exact for repeated equal looks)."""
        for i, j, h in zip(hx.tolist(), hy.tolist(), heights.tolist(), strict=True):
            self.hits[i, j] += 1
            self.height_estimate_m[i, j] += (h - self.height_estimate_m[i, j]) / self.hits[i, j]

    def _fuse_looks(self, looked: np.ndarray, hit: np.ndarray) -> int:
        """The log-odds update of every looked-at cell; the views follow. New decided cells."""
        step = np.where(hit[looked], self._hit, self._miss)
        self.log_odds[looked] = np.clip(self.log_odds[looked] + step, self._lo, self._hi)
        self.looks[looked] += 1
        self.snapshot |= looked
        before = int(np.count_nonzero(self.known))
        if self._support:  # a look can change its cells' neighbours: the whole map
            looked = np.ones_like(looked)
        lo = self.log_odds[looked]
        occupied = self.occupied()[looked]
        self.known[looked] = occupied | (lo < self._free)
        self.known_height_m[looked] = np.where(occupied, self.height_estimate_m[looked], 0.0)
        return max(0, int(np.count_nonzero(self.known)) - before)


def make_twin(
    cfg: Config, grid: Grid, true_height_m: np.ndarray, rng: np.random.Generator
) -> TwinMap:
    """The twin ``cfg.sensing.model`` asks for: perfect (``none``) or occupancy (``isac``).

    The occupancy twin draws from a stream spawned off ``rng``, which leaves ``rng``'s
    own draws (the fading) as they are.
    """
    if cfg.sensing.exact:
        return TwinMap(grid, true_height_m)
    return OccupancyTwin(grid, true_height_m, cfg.sensing, cfg.area.height_m, rng.spawn(1)[0])


def map_quality(twin: OccupancyTwin, true_height_m: np.ndarray) -> tuple[float, float]:
    """(precision, recall) of the occupied cells against the true buildings.

    Both over the cells looked at at least twice (one look cannot tell a missed
    detection from a free cell, nor a false alarm from a building): precision is the
    share of those the map holds occupied that are building cells (1 when it holds none),
    recall the share of their building cells it holds occupied (1 when there are none).
    """
    twice = twin.looks >= 2
    occupied = twin.occupied() & twice
    building = (true_height_m > 0) & twice
    held, seen = int(np.count_nonzero(occupied)), int(np.count_nonzero(building))
    hits = int(np.count_nonzero(occupied & building))
    return (hits / held if held else 1.0), (hits / seen if seen else 1.0)
