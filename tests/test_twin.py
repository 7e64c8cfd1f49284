import math

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.twin.footprint import disk_mask, grid_of, sensing_radius_m
from skytwin.twin.shield import SHIELD_MODES, BoxIndex, Shield
from skytwin.twin.twinmap import CoverageMap, TwinMap, sense_and_cover
from skytwin.world.city import height_map_m, scene_from_seed
from skytwin.world.geometry import segments_hit_boxes

CFG = Config()
AREA = CFG.area
GRID = grid_of(AREA)
CX, CY = np.meshgrid(GRID.centres_x_m, GRID.centres_y_m, indexing="ij")


def _brute_disk(x: float, y: float, r: float) -> np.ndarray:
    return np.hypot(CX - x, CY - y) <= r


def _cell_boxes(heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every cell with height > 0 as a box, over the whole grid (brute force)."""
    ii, jj = np.nonzero(heights > 0)
    lo = np.column_stack([GRID.edges_x_m[ii], GRID.edges_y_m[jj], np.zeros(len(ii))])
    hi = np.column_stack([GRID.edges_x_m[ii + 1], GRID.edges_y_m[jj + 1], heights[ii, jj]])
    return lo, hi


def _brute_gap_m(point, lo: np.ndarray, hi: np.ndarray) -> float:
    """L-infinity distance from a point to the nearest box (inf without boxes)."""
    if not len(lo):
        return np.inf
    return float(np.maximum(lo - np.asarray(point), np.asarray(point) - hi).max(axis=1).min())


def _brute_hits(p, q, heights: np.ndarray) -> bool:
    """The shield's rule against every cell box: within the clearance, or, for a UAV
    already inside it, closer than it is now; from inside cells: ending in a cell, or
    breaking that rule for the other cells."""
    lo, hi = _cell_boxes(heights)
    if not len(lo):
        return False
    c = CFG.uav.clearance_m
    own = np.maximum(lo - np.asarray(p), np.asarray(p) - hi).max(axis=1) <= 0.0
    if own.any() and _brute_gap_m(q, lo, hi) <= 0.0:
        return True
    lo, hi = lo[~own], hi[~own]
    gap = _brute_gap_m(p, lo, hi)
    if not len(lo):
        return False
    return bool(segments_hit_boxes(p, q, lo, hi, min(c, gap - 1e-6) if gap < c else c).any())


def test_disk_mask_equals_brute_force():
    rng = np.random.default_rng(0)
    for _ in range(300):
        x, y = rng.uniform(-100, 1100, 2)
        r = rng.uniform(0, 150)
        assert np.array_equal(disk_mask(np.array([x, y]), r, AREA), _brute_disk(x, y, r))


def test_disk_mask_counts_and_errors():
    # centred on a cell centre: radius 10 m holds the cell and its 4 edge neighbours
    assert disk_mask(np.array([505.0, 505.0, 70.0]), 10.0, AREA).sum() == 5
    assert disk_mask(np.array([505.0, 505.0]), 0.0, AREA).sum() == 1
    with pytest.raises(ValueError, match="radius_m"):
        disk_mask(np.array([0.0, 0.0]), -1.0, AREA)


def test_sensing_reveals_exactly_the_footprint_with_true_heights():
    scene = scene_from_seed(CFG, 3)
    true_h = height_map_m(scene, AREA)
    twin = TwinMap(GRID, true_h)
    rng = np.random.default_rng(1)
    union = np.zeros_like(twin.known)
    for _ in range(200):
        x, y = rng.uniform(0, 1000, 2)
        r = sensing_radius_m(rng.uniform(10, 140), CFG.radio.beta_sen_rad)
        footprint = _brute_disk(x, y, r)
        new = twin.sense(x, y, r)
        assert new == np.count_nonzero(footprint & ~union)
        union |= footprint
        assert np.array_equal(twin.snapshot, footprint)  # only the latest sensing
        assert np.array_equal(twin.known, union)
        assert np.array_equal(twin.known_height_m, np.where(union, true_h, 0.0))
    assert np.array_equal(twin.snapshot_height_m(), np.where(twin.snapshot, true_h, 0.0))


def test_fused_kernel_equals_sense_then_cover():
    true_h = height_map_m(scene_from_seed(CFG, 4), AREA)
    ref, fast = TwinMap(GRID, true_h), TwinMap(GRID, true_h)
    ref_cov, fast_cov = CoverageMap(GRID), CoverageMap(GRID)
    rng = np.random.default_rng(2)
    for _ in range(300):
        x, y = rng.uniform(-50, 1050, 2)
        z = rng.uniform(10, 140)
        r_sen, r_com = z * math.tan(math.pi / 6), z * math.tan(math.pi / 4)
        expected = (ref.sense(x, y, r_sen), ref_cov.cover(x, y, r_com))
        assert sense_and_cover(fast, fast_cov, x, y, r_sen, r_com) == expected
        for name in ("known", "known_height_m", "snapshot"):
            assert np.array_equal(getattr(fast, name), getattr(ref, name)), name
        assert np.array_equal(fast_cov.covered, ref_cov.covered)
        assert np.array_equal(ref_cov.covered, ref_cov.covered | _brute_disk(x, y, r_com))


def test_twin_map_rejects_a_wrong_shape():
    with pytest.raises(ValueError, match="shape"):
        TwinMap(GRID, np.zeros((3, 3)))


def test_box_index_equals_segments_hit_boxes():
    rng = np.random.default_rng(3)
    lo = np.column_stack([rng.uniform(0, 900, (40, 2)), np.zeros(40)])
    hi = lo + np.column_stack([rng.uniform(10, 100, (40, 2)), rng.uniform(20, 150, 40)])
    for n_boxes in (8, 40):  # the Python and the numpy prefilter
        index = BoxIndex(lo[:n_boxes], hi[:n_boxes], 5.0)
        for _ in range(500):
            p = rng.uniform([0, 0, 0], [1000, 1000, 150])
            q = p + rng.normal(0, 60, 3)
            want = segments_hit_boxes(p, q, lo[:n_boxes], hi[:n_boxes], 5.0).any()
            assert index.segment_hits(tuple(p), tuple(q)) == want


def _random_twin(seed: int, n_senses: int) -> TwinMap:
    cfg = CFG.override({"city.obstacle_ratio": 0.08})
    true_h = height_map_m(scene_from_seed(cfg, seed), AREA)
    twin = TwinMap(GRID, true_h)
    rng = np.random.default_rng(seed)
    for _ in range(n_senses):
        twin.sense(*rng.uniform(0, 1000, 2), rng.uniform(20, 80))
    return twin


def _random_moves(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    p = rng.uniform([0, 0, 10], [1000, 1000, 140], (n, 3))
    return p, p + rng.uniform(-48, 48, (n, 3))


def _believed(twin: TwinMap, mode: str) -> np.ndarray:
    if mode == "twin":
        return twin.known_height_m
    if mode == "snapshot":
        return np.where(twin.snapshot, twin.known_height_m, 0.0)
    return np.where(twin.known, twin.known_height_m, AREA.height_m)


@pytest.mark.parametrize("mode", SHIELD_MODES)
def test_shield_equals_brute_force_over_the_whole_map(mode):
    """Random moves in dense random cities: the windowed shield decides exactly as a
    brute-force test of the segment against every believed cell box (strict mode has
    ~10 000 boxes per test, so it gets fewer moves)."""
    shield = Shield(CFG, GRID, mode)
    rng = np.random.default_rng(7)
    averted, per_city = 0, 400 if mode == "strict" else 2500
    for seed in range(4):
        twin = _random_twin(seed, n_senses=40)
        believed = _believed(twin, mode)
        for p, q in zip(*_random_moves(rng, per_city), strict=True):
            want = shield.leaves_area(q) or _brute_hits(p, q, believed)
            got = shield.averted(tuple(p), tuple(q), twin)
            assert got == want, (mode, p, q)
            averted += got
    assert 0 < averted < 4 * per_city  # both outcomes were exercised


def test_twin_mode_never_executes_a_move_near_a_revealed_building():
    """10 000 random moves, checked by 200 points along each executed segment: a move
    from outside the clearance of every known cell never comes within it; a move from
    inside it (the cell was revealed late) never comes closer than it started."""
    shield = Shield(CFG, GRID, "twin")
    rng = np.random.default_rng(8)
    c = CFG.uav.clearance_m
    executed = started_inside = 0
    for seed in range(10, 14):
        twin = _random_twin(seed, n_senses=60)
        lo, hi = _cell_boxes(twin.known_height_m)
        for p, q in zip(*_random_moves(rng, 2500), strict=True):
            if shield.averted(tuple(p), tuple(q), twin):
                continue
            executed += 1
            start_gap = _brute_gap_m(p, lo, hi)
            along = p + np.linspace(0.0, 1.0, 200)[:, None] * (q - p)
            near = np.all((lo <= np.maximum(p, q) + c) & (hi >= np.minimum(p, q) - c), axis=1)
            x = along[:, None, :]  # boxes farther than c from the segment's bounding box
            gaps = np.maximum(lo[near] - x, x - hi[near]).max(axis=2)  # cannot matter
            closest = gaps.min() if gaps.size else np.inf
            if start_gap >= c:
                assert closest > c - 1e-9, (p, q)
            elif start_gap > 0.0:
                started_inside += 1
                assert closest >= start_gap - 1e-5, (p, q)
    assert executed > 1000 and started_inside > 10


def test_a_uav_inside_the_clearance_of_a_late_revealed_cell_can_leave_but_not_approach():
    """The deadlock of a literal step 3: the UAV 0.3 m from a cell revealed after it
    arrived (9.3 m from the true wall). Away and along the wall pass, towards is vetoed."""
    true_h = np.zeros((AREA.grid_m, AREA.grid_n))
    true_h[1:9, 11:17] = 109.0  # cells x in [10, 90], y in [110, 170]
    twin = TwinMap(GRID, true_h)
    twin.sense(50.0, 140.0, 100.0)
    shield = Shield(CFG, GRID, "twin")
    p = (18.3, 109.7, 67.6)
    assert not shield.averted(p, (18.3, 70.0, 67.6), twin)  # away
    assert not shield.averted(p, (50.0, 109.7, 67.6), twin)  # along the wall
    assert not shield.averted(p, (18.3, 105.0, 30.0), twin)  # away and down
    assert shield.averted(p, (18.3, 109.9, 67.6), twin)  # 0.2 m closer
    assert shield.averted(p, (18.3, 150.0, 67.6), twin)  # into it
    inside = (14.0, 112.0, 67.6)  # inside a known cell (not the true building), 6 m from
    assert not shield.averted(inside, (14.0, 80.0, 67.6), twin)  # the next: out, clear of it
    assert shield.averted(inside, (30.0, 130.0, 67.6), twin)
    assert shield.averted(inside, (45.0, 104.0, 67.6), twin)  # out, but through the next cell


def test_a_ghost_in_the_uavs_cell_does_not_let_it_fly_through_the_building_beside_it():
    """Regulated-heavy city 58 under noise, built by hand: the twin holds a false alarm
    (136 m) in the cell the UAV stands in, beside a real building 10 m thick. The UAV's
    own cell is free-space evidence for leaving it, not for crossing the building: the
    move through the building (ending in free space beyond) is averted, no crash; the
    move away from the building is flown. (Checked only at its end, the move through
    once passed the shield and crashed.)"""
    from skytwin.simulator import Simulator
    from skytwin.world.kinematics import displacement_to_action
    from skytwin.world.scene import Scene

    cfg = CFG.override({"uav.start_m": (94.0, 125.0, 50.0), "radio.fading": False})
    wall_lo, wall_hi = [100.0, 100.0, 0.0], [110.0, 150.0, 100.0]  # cells i = 10, j 10..14
    scene = Scene(np.array([wall_lo]), np.array([wall_hi]), np.array([[500.0, 500.0, 0.0]]))
    for towards, hits_wall in ((20.0, True), (-20.0, False)):
        sim = Simulator(cfg, scene, [0], "twin", np.random.default_rng(0))
        believed = sim.true_height_m.copy()
        believed[9, 12] = 136.0  # the ghost: the UAV's cell, x 90-100 m, y 120-130 m
        sim.use_twin(TwinMap(GRID, believed))
        assert sim.known[9, 12] and sim.known_height_m[10, 12] == 100.0
        delta = np.array([towards, 0.0, 0.0])
        step = displacement_to_action(delta, cfg.uav.v_max_mps, cfg.slot.slot_s, np.float64)
        out = sim.step(step)
        assert sim.crashes_total == 0
        assert out.averted == hits_wall, towards


def test_snapshot_mode_forgets_what_is_not_in_the_latest_sensing():
    true_h = np.zeros((AREA.grid_m, AREA.grid_n))
    true_h[50:55, 50:55] = 100.0  # a building at x, y in [500, 550]
    twin = TwinMap(GRID, true_h)
    twin.sense(525.0, 525.0, 60.0)  # reveal it
    p, q = (470.0, 525.0, 50.0), (510.0, 525.0, 50.0)  # flies into it
    assert Shield(CFG, GRID, "twin").averted(p, q, twin)
    assert Shield(CFG, GRID, "snapshot").averted(p, q, twin)
    twin.sense(200.0, 200.0, 30.0)  # the latest sensing is elsewhere now
    assert Shield(CFG, GRID, "twin").averted(p, q, twin)
    assert not Shield(CFG, GRID, "snapshot").averted(p, q, twin)
    assert Shield(CFG, GRID, "strict").averted((200.0, 200.0, 50.0), (240.0, 200.0, 50.0), twin)


def test_shield_area_limits_and_modes():
    shield = Shield(CFG, GRID, "twin")
    twin = TwinMap(GRID, np.zeros((AREA.grid_m, AREA.grid_n)))
    inside = (500.0, 500.0, 50.0)
    assert not shield.averted(inside, (520.0, 500.0, 60.0), twin)
    assert not shield.averted(inside, (500.0, 500.0, 10.0), twin)  # z_min is allowed
    for q in [
        (500.0, 500.0, 9.9),
        (500.0, 500.0, 140.1),
        (-0.1, 500.0, 50.0),
        (500.0, 1000.1, 50.0),
    ]:
        assert shield.averted(inside, q, twin), q
    with pytest.raises(ValueError, match="shield_mode"):
        Shield(CFG, GRID, "oracle")
