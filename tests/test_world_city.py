"""City generation: placement rules, height statistics, volume ratio, errors, height map.

The rule checks below use their own distance code (a point clipped to a rectangle and
the corners of each rectangle), independent of the generator's.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from skytwin.config import Config
from skytwin.world.city import (
    SceneGenerationError,
    generate_scene,
    height_map_m,
    obstacle_ratio,
    scene_from_seed,
)
from skytwin.world.scene import Scene

CFG = Config()


def _point_rect_m(p, lo, hi) -> float:
    """Euclidean distance from a 2-D point to a closed rectangle."""
    return float(np.linalg.norm(np.asarray(p) - np.clip(p, lo, hi)))


def _rect_rect_m(lo_a, hi_a, lo_b, hi_b) -> float:
    """Distance between disjoint rectangles: the nearest pair always involves a corner."""
    corners = lambda lo, hi: [(x, y) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]  # noqa: E731
    d_a = min(_point_rect_m(c, lo_b, hi_b) for c in corners(lo_a, hi_a))
    d_b = min(_point_rect_m(c, lo_a, hi_a) for c in corners(lo_b, hi_b))
    return min(d_a, d_b)


def _check_rules(scene: Scene, cfg: Config) -> None:
    """Assert every placement rule of docs/design.md section 2 on one scene."""
    c, a = cfg.city, cfg.area
    lo, hi = scene.box_min_m, scene.box_max_m
    assert np.all(lo[:, 2] == 0.0)
    assert (
        np.all(lo[:, :2] >= 0) and np.all(hi[:, 0] <= a.size_x_m) and np.all(hi[:, 1] <= a.size_y_m)
    )
    sides = hi[:, :2] - lo[:, :2]
    assert np.all(sides >= c.side_min_m - 1e-9) and np.all(sides <= c.side_max_m + 1e-9)
    assert np.all(hi[:, 2] >= c.height_min_m - 1e-9) and np.all(hi[:, 2] <= c.height_max_m)
    for i in range(scene.n_buildings):
        assert _point_rect_m(cfg.uav.start_m[:2], lo[i, :2], hi[i, :2]) >= max(
            c.start_clearance_m, 1e-12
        )
        assert _point_rect_m(cfg.radio.bs_m[:2], lo[i, :2], hi[i, :2]) > 0.0
        for j in range(i):
            overlap = np.all(lo[i, :2] < hi[j, :2]) and np.all(lo[j, :2] < hi[i, :2])
            assert not overlap, f"footprints {i} and {j} overlap"
            gap = _rect_rect_m(lo[i, :2], hi[i, :2], lo[j, :2], hi[j, :2])
            assert gap >= c.gap_m - 1e-9 and gap > 0, (
                f"footprints {i} and {j} only {gap:.2f} m apart"
            )
    users = scene.users_m
    assert users.shape == (cfg.mission.n_users, 3) and np.all(users[:, 2] == 0.0)
    e = c.gu_edge_clearance_m
    assert np.all(users[:, :2] >= e) and np.all(users[:, 0] <= a.size_x_m - e)
    assert np.all(users[:, 1] <= a.size_y_m - e)
    for u in users:
        for i in range(scene.n_buildings):
            assert _point_rect_m(u[:2], lo[i, :2], hi[i, :2]) >= max(
                c.gu_building_clearance_m, 1e-12
            )


def test_default_scenes_follow_every_rule():
    for seed in range(80):
        scene = scene_from_seed(CFG, seed)
        assert scene.n_buildings == 8 and scene.n_users == 10 and scene.seed == seed
        _check_rules(scene, CFG)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_buildings=st.integers(0, 30),
    n_users=st.integers(1, 80),
    gap_m=st.sampled_from([0.0, 20.0, 45.0]),
    gu_clear_m=st.sampled_from([0.0, 5.0, 30.0]),
)
def test_property_rules_hold_for_other_requests(seed, n_buildings, n_users, gap_m, gu_clear_m):
    cfg = CFG.override(
        {
            "city.n_buildings": n_buildings,
            "mission.n_users": n_users,
            "city.gap_m": gap_m,
            "city.gu_building_clearance_m": gu_clear_m,
            "city.start_clearance_m": 0.0 if gap_m == 0.0 else 60.0,
        }
    )
    scene = scene_from_seed(cfg, seed)
    assert scene.n_buildings == n_buildings
    _check_rules(scene, cfg)


def _truncated_rayleigh_cdf(h, scale=100.0, lo=40.0, hi=150.0):
    ray = lambda x: 1.0 - np.exp(-(x**2) / (2 * scale**2))  # noqa: E731
    return (ray(np.clip(h, lo, hi)) - ray(lo)) / (ray(hi) - ray(lo))


def test_heights_follow_the_truncated_rayleigh_and_sides_the_uniform():
    scenes = [scene_from_seed(CFG, 10_000 + s) for s in range(500)]
    heights = np.concatenate([s.box_max_m[:, 2] for s in scenes])
    sides = np.concatenate([(s.box_max_m - s.box_min_m)[:, :2].ravel() for s in scenes])
    assert len(heights) == 4000
    assert stats.kstest(heights, _truncated_rayleigh_cdf).pvalue > 0.01
    # power check: the untruncated Rayleigh is clearly rejected on the same heights
    assert stats.kstest(heights, stats.rayleigh(scale=100.0).cdf).pvalue < 1e-6
    assert stats.kstest(sides, stats.uniform(40.0, 60.0).cdf).pvalue > 0.01


@pytest.mark.parametrize("ratio", [0.02, 0.04, 0.06, 0.08, 0.10])
def test_obstacle_ratio_target_is_hit(ratio):
    cfg = CFG.override({"city.obstacle_ratio": ratio})
    for seed in range(15):
        scene = scene_from_seed(cfg, seed)
        got = obstacle_ratio(scene, cfg.area)
        assert abs(got - ratio) <= 0.1 * ratio, f"seed {seed}: ratio {got} for target {ratio}"
        if seed < 3:
            _check_rules(scene, cfg)


def test_obstacle_ratio_is_volume_over_area_volume():
    scene = Scene(
        box_min_m=[[0, 0, 0], [200, 200, 0]], box_max_m=[[50, 40, 100], [300, 260, 30]], users_m=[]
    )
    assert obstacle_ratio(scene, CFG.area) == pytest.approx((50 * 40 * 100 + 100 * 60 * 30) / 1.5e8)


@pytest.mark.parametrize(
    ("changes", "what", "fragment"),
    [
        ({"city.n_buildings": 500}, "buildings", "placed 0 of 500"),  # refused up front
        ({"city.n_buildings": 150}, "buildings", "of 150 after city.max_attempts"),
        ({"city.obstacle_ratio": 0.2, "city.max_attempts": 50}, "buildings", "obstacle ratio"),
        ({"city.side_min_m": 1500.0, "city.side_max_m": 2000.0}, "buildings", "does not fit"),
        ({"city.height_min_m": 600.0, "city.height_max_m": 700.0}, "buildings", "probability"),
        ({"mission.n_users": 1000, "city.gu_edge_clearance_m": 500.0}, "users", "no ground"),
        ({"city.gu_building_clearance_m": 900.0}, "users", "placed 0 of 10"),
    ],
)
def test_impossible_requests_raise_quickly(changes, what, fragment):
    cfg = CFG.override(changes)
    t0 = time.perf_counter()
    with pytest.raises(SceneGenerationError) as err:
        scene_from_seed(cfg, 0)
    assert time.perf_counter() - t0 < 3.0
    assert str(err.value).startswith(what) and fragment in str(err.value), str(err.value)


def test_same_seed_same_scene_different_seed_different_scene():
    a, b, c = scene_from_seed(CFG, 42), scene_from_seed(CFG, 42), scene_from_seed(CFG, 43)
    for name in ("box_min_m", "box_max_m", "users_m"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.box_min_m, c.box_min_m)
    assert not np.array_equal(a.users_m, c.users_m)
    d = generate_scene(CFG, np.random.default_rng(42))
    np.testing.assert_array_equal(a.box_max_m, d.box_max_m)
    assert d.seed is None


def test_empty_city():
    cfg = CFG.override({"city.n_buildings": 0})
    scene = scene_from_seed(cfg, 1)
    assert scene.box_min_m.shape == (0, 3) and scene.n_users == 10
    assert not height_map_m(scene, cfg.area).any()
    assert obstacle_ratio(scene, cfg.area) == 0.0


def _brute_height_map(scene: Scene, area) -> np.ndarray:
    out = np.zeros((area.grid_m, area.grid_n))
    cx, cy = area.cell_x_m, area.cell_y_m
    for ix in range(area.grid_m):
        for iy in range(area.grid_n):
            for lo, hi in zip(scene.box_min_m, scene.box_max_m, strict=True):
                ox = min(hi[0], (ix + 1) * cx) - max(lo[0], ix * cx)
                oy = min(hi[1], (iy + 1) * cy) - max(lo[1], iy * cy)
                if ox > 0 and oy > 0:
                    out[ix, iy] = max(out[ix, iy], hi[2])
    return out


def test_height_map_equals_brute_force_per_cell():
    for seed in range(2):
        scene = scene_from_seed(CFG, seed)
        np.testing.assert_array_equal(
            height_map_m(scene, CFG.area), _brute_height_map(scene, CFG.area)
        )
    odd = CFG.override({"area.grid_m": 37, "area.grid_n": 23, "area.size_y_m": 800.0})
    scene = scene_from_seed(odd.override({"city.n_buildings": 12}), 5)
    np.testing.assert_array_equal(height_map_m(scene, odd.area), _brute_height_map(scene, odd.area))


def test_height_map_on_cell_boundaries_and_overlaps():
    scene = Scene(  # [30, 70] covers cells 3..6 only; a touching edge adds no cell
        box_min_m=[[30, 30, 0], [50, 50, 0], [995, 0, 0], [500, 500, 0]],
        box_max_m=[[70, 70, 60], [55, 80, 90], [1000, 5, 40], [500, 600, 120]],  # last: zero width
        users_m=[],
    )
    hm = height_map_m(scene, CFG.area)
    np.testing.assert_array_equal(hm, _brute_height_map(scene, CFG.area))
    assert hm[3, 3] == 60 and hm[6, 6] == 60 and hm[7, 3] == 0 and hm[3, 7] == 0
    assert hm[5, 5] == 90 and hm[5, 7] == 90 and hm[99, 0] == 40
    assert hm[50].sum() == 0 and (hm > 0).sum() == 16 + 1 + 1


def test_generation_and_height_map_are_fast():
    t0 = time.perf_counter()
    scenes = [scene_from_seed(CFG, s) for s in range(200)]
    t1 = time.perf_counter()
    for s in scenes:
        height_map_m(s, CFG.area)
    t2 = time.perf_counter()
    assert (t1 - t0) / 200 < 5e-3, f"{(t1 - t0) / 200 * 1e3:.2f} ms per default scene"
    assert (t2 - t1) / 200 < 1e-3, f"{(t2 - t1) / 200 * 1e3:.2f} ms per height map"


def test_an_obstacle_ratio_the_generator_cannot_pack_is_refused_by_the_config():
    from skytwin.config import ConfigError

    with pytest.raises(
        ConfigError, match=r"obstacle_ratio = 0.5 is out of range; allowed \[0.0, 0.2\]"
    ):
        CFG.override({"city.obstacle_ratio": 0.5})
