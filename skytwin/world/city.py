"""Random city generation from a seed (docs/design.md section 2).

Buildings are axis-aligned boxes standing on the ground. They are placed by rejection
sampling, one candidate at a time in draw order (the tests are vectorised over a batch
of candidates, and the batch is then accepted greedily in order, which gives exactly
the result of one-by-one rejection sampling on the same draws):

* footprint sides uniform in [side_min_m, side_max_m], each side independently; the
  lower-left corner uniform such that the footprint lies inside the area;
* the Euclidean distance between two footprints (closest points of the rectangles) is
  at least ``gap_m``;
* the horizontal distance from the UAV start to every footprint is at least
  ``start_clearance_m``, and no footprint covers the BS's horizontal position (our
  reading of "not over the BS": the BS lies outside the closed footprint);
* heights Rayleigh(``height_scale_m``), re-drawn until inside [height_min_m, height_max_m].

GUs are uniform on the ground (z = 0) in the area shrunk by ``gu_edge_clearance_m`` and
re-drawn while closer than ``gu_building_clearance_m`` to a footprint.

Obstacle volume ratio mode (``city.obstacle_ratio`` set): buildings are added with the
rules above until the total volume reaches ``ratio * area volume``; the last building
is then trimmed so that the total hits the target: its height is lowered to the exact
value when that stays >= height_min_m; otherwise its footprint is shrunk about its
centre (sides kept >= side_min_m; shrinking keeps every gap and clearance) at
height_min_m; if even the smallest building (side_min^2 * height_min) overshoots, the
closer of dropping it and keeping that smallest building is used. The total then hits
the target exactly, or within side_min^2 * height_min / 2 (32 000 m^3, about 1 % of the
0.02 target with the defaults). The trimmed building's height and sides leave the
nominal distributions; every other building keeps them.

Every distance rule also requires a distance > 0, so a clearance or gap of 0 still
forbids overlapping or touching footprints, a footprint over the start, and a GU on or
inside a footprint.

Requests that cannot be met raise :class:`SceneGenerationError` naming what failed,
how many were placed of how many asked, and why; obviously impossible requests are
refused before any sampling, and sampling stops after ``city.max_attempts`` candidates.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.config import AreaConfig, CityConfig, Config
from skytwin.world.scene import Scene

_MAX_BATCH = 256
_MIN_HEIGHT_ACCEPT = 1e-3


class SceneGenerationError(ValueError):
    """A requested city or set of GUs cannot be generated under the placement rules."""


def _rect_gap_m(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray):
    """Euclidean distance between axis-aligned rectangles (broadcast over leading axes).

    Args:
        lo_a: (..., 2) lower corners of the first rectangles [m] (a point: lo == hi).
        hi_a: (..., 2) upper corners of the first rectangles [m].
        lo_b: (..., 2) lower corners of the second rectangles [m].
        hi_b: (..., 2) upper corners of the second rectangles [m].

    Returns:
        (...) distance [m], 0 where they touch or overlap.
    """
    sep = np.maximum(np.maximum(lo_b - hi_a, lo_a - hi_b), 0.0)
    return np.hypot(sep[..., 0], sep[..., 1])


def _clear(dist_m: np.ndarray, need_m: float) -> np.ndarray:
    """Distance rule: at least ``need_m`` and never touching (so 0 still forbids overlap)."""
    return (dist_m >= need_m) & (dist_m > 0.0)


def _truncated_rayleigh_accept(city: CityConfig) -> float:
    """P(height_min <= h <= height_max) for h ~ Rayleigh(height_scale)."""
    s2 = 2.0 * city.height_scale_m**2
    return math.exp(-(city.height_min_m**2) / s2) - math.exp(-(city.height_max_m**2) / s2)


def _draw_heights_m(city: CityConfig, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count,) Rayleigh heights [m], each re-drawn until inside [height_min, height_max]."""
    accept = _truncated_rayleigh_accept(city)
    out: list[np.ndarray] = []
    have = 0
    while have < count:
        batch = min(int(1.3 * (count - have) / accept) + 8, 100_000)
        h = rng.rayleigh(city.height_scale_m, size=batch)
        keep = h[(h >= city.height_min_m) & (h <= city.height_max_m)][: count - have]
        out.append(keep)
        have += len(keep)
    return np.concatenate(out) if out else np.zeros(0)


def _draw_footprints(city: CityConfig, area: AreaConfig, size: int, rng: np.random.Generator):
    """(size, 2) lower and upper corners [m] of candidate footprints inside the area."""
    sides = rng.uniform(city.side_min_m, city.side_max_m, size=(size, 2))
    span = np.array([area.size_x_m, area.size_y_m]) - sides
    lo = rng.uniform(size=(size, 2)) * np.maximum(span, 0.0)
    return lo, lo + sides, np.all(span >= 0.0, axis=1)


def _greedy_accept(conflict: np.ndarray, need: int) -> list[int]:
    """Indices accepted by in-order rejection given (N, N) pairwise conflicts."""
    ok = np.ones(len(conflict), dtype=bool)
    accepted: list[int] = []
    while len(accepted) < need and len(ok):
        i = int(ok.argmax())
        if not ok[i]:
            break
        accepted.append(i)
        ok &= ~conflict[i]
        ok[i] = False
    return accepted


class _Placer:
    """Rejection sampler of footprints that remembers what it placed and what it spent."""

    def __init__(self, cfg: Config, rng: np.random.Generator) -> None:
        self.city, self.area, self.rng = cfg.city, cfg.area, rng
        self.start_xy = np.asarray(cfg.uav.start_m[:2], dtype=float)
        self.bs_xy = np.asarray(cfg.radio.bs_m[:2], dtype=float)
        self.lo = np.zeros((0, 2))
        self.hi = np.zeros((0, 2))
        self.attempts = 0

    def _valid(self, lo: np.ndarray, hi: np.ndarray, inside: np.ndarray) -> np.ndarray:
        """(N,) candidates that keep the start, BS and gap rules w.r.t. placed footprints."""
        start_m = _rect_gap_m(lo, hi, self.start_xy, self.start_xy)
        ok = inside & _clear(start_m, self.city.start_clearance_m)
        ok &= _rect_gap_m(lo, hi, self.bs_xy, self.bs_xy) > 0.0
        if len(self.lo):
            gaps = _rect_gap_m(lo[:, None], hi[:, None], self.lo[None], self.hi[None])
            ok &= np.all(_clear(gaps, self.city.gap_m), axis=1)
        return ok

    def place(self, need: int) -> int:
        """Place up to ``need`` more footprints; return how many were placed."""
        placed = 0
        while placed < need and self.attempts < self.city.max_attempts:
            size = min(max(4 * (need - placed), 16), _MAX_BATCH)
            size = min(size, self.city.max_attempts - self.attempts)
            lo, hi, inside = _draw_footprints(self.city, self.area, size, self.rng)
            ok = np.flatnonzero(self._valid(lo, hi, inside))  # pairwise tests only among these
            lo_ok, hi_ok = lo[ok], hi[ok]
            conflict = _rect_gap_m(lo_ok[:, None], hi_ok[:, None], lo_ok[None], hi_ok[None])
            got = ok[_greedy_accept(~_clear(conflict, self.city.gap_m), need - placed)].tolist()
            filled = len(got) == need - placed
            self.attempts += got[-1] + 1 if filled else size
            self.lo, self.hi = np.vstack([self.lo, lo[got]]), np.vstack([self.hi, hi[got]])
            placed += len(got)
        return placed


def _refuse_impossible_buildings(city: CityConfig, area: AreaConfig, n: int) -> None:
    """Raise before sampling when ``n`` footprints cannot fit under the rules at all.

    Footprints at Euclidean distance >= gap are disjoint once each is grown by
    gap / (2 sqrt 2) on every side, so n (side_min + gap / sqrt 2)^2 must fit into the
    area grown by the same margin.
    """
    if n == 0:
        return
    if city.side_min_m > min(area.size_x_m, area.size_y_m):
        raise SceneGenerationError(
            f"buildings: side_min_m = {city.side_min_m} m does not fit the "
            f"{area.size_x_m} x {area.size_y_m} m area; placed 0 of {n}"
        )
    g = city.gap_m / math.sqrt(2.0)
    need = n * (city.side_min_m + g) ** 2
    room = (area.size_x_m + g) * (area.size_y_m + g)
    if need > room:
        raise SceneGenerationError(
            f"buildings: {n} footprints of side >= {city.side_min_m} m with gaps >= "
            f"{city.gap_m} m need at least {need:.3g} m^2 but the area offers {room:.3g} m^2; "
            f"placed 0 of {n}. Lower city.n_buildings (or obstacle_ratio) or the sizes."
        )
    if _truncated_rayleigh_accept(city) < _MIN_HEIGHT_ACCEPT:
        raise SceneGenerationError(
            f"buildings: a Rayleigh(scale {city.height_scale_m} m) height falls in "
            f"[{city.height_min_m}, {city.height_max_m}] m with probability "
            f"{_truncated_rayleigh_accept(city):.2e}; re-drawing cannot work"
        )


def _crowded(what: str, placed: int, asked: int, city: CityConfig, why: str = "") -> str:
    """Error message for a rejection sampler that ran out of attempts."""
    return (
        f"{what}: placed {placed} of {asked} after city.max_attempts = {city.max_attempts} "
        f"candidates; {why or 'the area is too crowded for the placement rules'}"
    )


def _buildings_by_count(placer: _Placer, n: int) -> np.ndarray:
    """Place ``n`` footprints and draw their heights; (n,) heights [m]."""
    _refuse_impossible_buildings(placer.city, placer.area, n)
    placed = placer.place(n)
    if placed < n:
        why = (
            f"sides {placer.city.side_min_m}..{placer.city.side_max_m} m, gaps >= "
            f"{placer.city.gap_m} m, >= {placer.city.start_clearance_m} m from the UAV start"
        )
        raise SceneGenerationError(_crowded("buildings", placed, n, placer.city, why))
    return _draw_heights_m(placer.city, n, placer.rng)


def _trim_last(placer: _Placer, heights_m: np.ndarray, remainder_m3: float) -> np.ndarray:
    """Trim the last building so that it holds ``remainder_m3``; may drop it (see module)."""
    c = placer.city
    lo, hi = placer.lo[-1], placer.hi[-1]
    sides = hi - lo
    if remainder_m3 / np.prod(sides) >= c.height_min_m:
        heights_m[-1] = remainder_m3 / np.prod(sides)
        return heights_m
    smallest_m3 = c.side_min_m**2 * c.height_min_m
    if remainder_m3 < smallest_m3 and remainder_m3 < smallest_m3 - remainder_m3:
        placer.lo, placer.hi = placer.lo[:-1], placer.hi[:-1]
        return heights_m[:-1]
    area_m2 = max(remainder_m3, smallest_m3) / c.height_min_m
    new = sides * math.sqrt(area_m2 / np.prod(sides))
    if new.min() < c.side_min_m:
        k = int(np.argmin(new))
        new[k] = c.side_min_m
        new[1 - k] = area_m2 / c.side_min_m
    centre = (lo + hi) / 2.0
    placer.lo[-1], placer.hi[-1] = centre - new / 2.0, centre + new / 2.0
    heights_m[-1] = c.height_min_m
    return heights_m


def _buildings_by_ratio(placer: _Placer, ratio: float) -> np.ndarray:
    """Add buildings until their volume reaches ratio * area volume, trimming the last."""
    c, a = placer.city, placer.area
    target_m3 = ratio * a.size_x_m * a.size_y_m * a.height_m
    mean_m3 = ((c.side_min_m + c.side_max_m) / 2) ** 2 * (c.height_min_m + c.height_max_m) / 2
    _refuse_impossible_buildings(c, a, math.ceil(target_m3 / (c.side_max_m**2 * c.height_max_m)))
    heights = np.zeros(0)
    while target_m3 > 0:
        volume_m3 = np.cumsum(np.prod(placer.hi - placer.lo, axis=1) * heights)
        if len(heights) and volume_m3[-1] >= target_m3:
            cut = int(np.searchsorted(volume_m3, target_m3)) + 1
            placer.lo, placer.hi, heights = placer.lo[:cut], placer.hi[:cut], heights[:cut]
            done_m3 = volume_m3[cut - 2] if cut > 1 else 0.0
            return _trim_last(placer, heights, target_m3 - done_m3)
        more = placer.place(math.ceil((target_m3 - volume_m3[-1:].sum()) / mean_m3) + 1)
        if more == 0:
            reached = volume_m3[-1:].sum() / (target_m3 / ratio)
            raise SceneGenerationError(
                f"buildings: placed {len(heights)} buildings reaching obstacle ratio "
                f"{reached:.4f} of the requested {ratio} after city.max_attempts = "
                f"{c.max_attempts} candidates; no room for another footprint under the rules"
            )
        heights = np.concatenate([heights, _draw_heights_m(c, more, placer.rng)])
    return heights


def _free_of_buildings(xy: np.ndarray, lo: np.ndarray, hi: np.ndarray, clear_m: float):
    """(N,) True where a ground point keeps ``clear_m`` from every footprint."""
    if not len(lo):
        return np.ones(len(xy), dtype=bool)
    return np.all(_clear(_rect_gap_m(xy[:, None], xy[:, None], lo[None], hi[None]), clear_m), 1)


def place_users(cfg: Config, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator):
    """(K, 3) GU positions [m] on the ground, clear of the edge and of footprints lo..hi (B, 2)."""
    c, a, k = cfg.city, cfg.area, cfg.mission.n_users
    edge = c.gu_edge_clearance_m
    if 2 * edge >= min(a.size_x_m, a.size_y_m):
        raise SceneGenerationError(
            f"users: gu_edge_clearance_m = {edge} m leaves no ground in the "
            f"{a.size_x_m} x {a.size_y_m} m area; placed 0 of {k}"
        )
    span = np.array([a.size_x_m, a.size_y_m]) - 2 * edge
    found, attempts = np.zeros((0, 2)), 0
    while len(found) < k and attempts < c.max_attempts:
        size = min(max(2 * (k - len(found)), 16), c.max_attempts - attempts)
        xy = edge + rng.uniform(size=(size, 2)) * span
        idx = np.flatnonzero(_free_of_buildings(xy, lo, hi, c.gu_building_clearance_m))
        idx = idx[: k - len(found)]
        attempts += int(idx[-1]) + 1 if len(idx) == k - len(found) else size
        found = np.vstack([found, xy[idx]])
    if len(found) < k:
        why = f"no free ground >= {c.gu_building_clearance_m} m from every footprint"
        raise SceneGenerationError(_crowded("users", len(found), k, c, why))
    return np.column_stack([found, np.zeros(k)])


def generate_scene(cfg: Config, rng: np.random.Generator, seed: int | None = None) -> Scene:
    """Generate a random city and K GUs under the rules of the module docstring.

    Args:
        cfg: the configuration (``city``, ``area``, ``uav.start_m``, ``radio.bs_m``,
            ``mission.n_users`` are read).
        rng: the source of randomness; the scene is a pure function of its state.
        seed: recorded in ``Scene.seed`` (not used to draw).

    Returns:
        The scene: (B, 3) box corners [m] with z from 0 to the height, (K, 3) GUs [m].

    Raises:
        SceneGenerationError: if the buildings or the GUs cannot be placed.
    """
    placer = _Placer(cfg, rng)
    if cfg.city.obstacle_ratio is None:
        heights = _buildings_by_count(placer, cfg.city.n_buildings)
    else:
        heights = _buildings_by_ratio(placer, cfg.city.obstacle_ratio)
    users = place_users(cfg, placer.lo, placer.hi, rng)
    box_min = np.column_stack([placer.lo, np.zeros(len(heights))])
    box_max = np.column_stack([placer.hi, heights])
    return Scene(box_min_m=box_min, box_max_m=box_max, users_m=users, seed=seed)


def scene_from_seed(cfg: Config, seed: int) -> Scene:
    """The scene of ``seed``: ``generate_scene`` with ``np.random.default_rng(seed)``."""
    return generate_scene(cfg, np.random.default_rng(seed), seed=seed)


def _cell_blocks(scene: Scene, area: AreaConfig) -> list[list[int]]:
    """Per building [ix0, iy0, ix1, iy1]: the cells [ix0, ix1) x [iy0, iy1) it overlaps.

    A cell overlaps the open interval (lo, hi) iff ix * cell < hi and (ix + 1) * cell > lo,
    i.e. ix in [floor(lo / cell), ceil(hi / cell)); zero-width buildings overlap nothing.
    """
    cell = np.array([area.cell_x_m, area.cell_y_m])
    lo, hi = scene.box_min_m[:, :2] / cell, scene.box_max_m[:, :2] / cell
    first = np.floor(lo)
    stop = np.where(hi > lo, np.ceil(hi), first)
    top = np.array([area.grid_m, area.grid_n, area.grid_m, area.grid_n])
    return np.clip(np.concatenate([first, stop], axis=1), 0, top).astype(int).tolist()


def height_map_m(scene: Scene, area: AreaConfig) -> np.ndarray:
    """The tallest building overlapping each grid cell (positive overlap area), 0 if none.

    Cell ``[ix, iy]`` covers x in [ix * cell_x, (ix + 1) * cell_x) and likewise y. The
    cell blocks of all buildings are computed at once; each building then raises its
    block with one ``np.maximum`` on a slice (about 0.05 ms for the default city).

    Args:
        scene: the city.
        area: the area and grid (m x n cells).

    Returns:
        (m, n) float heights [m].
    """
    out = np.zeros((area.grid_m, area.grid_n))
    heights = scene.box_max_m[:, 2].tolist()
    for (x0, y0, x1, y1), h in zip(_cell_blocks(scene, area), heights, strict=True):
        block = out[x0:x1, y0:y1]
        np.maximum(block, h, out=block)
    return out


def obstacle_ratio(scene: Scene, area: AreaConfig) -> float:
    """Total building volume / area volume (size_x * size_y * height)."""
    return scene.building_volume_m3() / (area.size_x_m * area.size_y_m * area.height_m)
