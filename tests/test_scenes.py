"""Scenario files: round trip, footprint fidelity, validation, GeoJSON and OSM import."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

from skytwin.agents.policies import load_policy
from skytwin.config import Config
from skytwin.evaluate import HELDOUT_SEED_BASE, evaluate, evaluate_files
from skytwin.methods import MethodError, get_method
from skytwin.planning.paths import merge_cells
from skytwin.scenes.file import (
    SceneFileError,
    draw_users,
    export_generated,
    load_scene_file,
    save_scene_file,
    shipped_scenes,
)
from skytwin.scenes.footprints import footprint_boxes, polygon
from skytwin.scenes.geojson import FALLBACK_HEIGHT_M, STOREY_M, ImportOptions, import_features
from skytwin.world.city import scene_from_seed
from skytwin.world.geometry import segments_hit_boxes

DATA = Path(__file__).parent / "data"


# -- round trip ----------------------------------------------------------------------
@pytest.mark.parametrize("method", ["dt-td3-ego-mix", "planner-twin"])
def test_an_exported_scene_flies_the_mission_of_its_seed(tmp_path, method):
    cfg = Config()
    path = save_scene_file(export_generated(cfg, HELDOUT_SEED_BASE + 3), tmp_path / "c.json")
    back = load_scene_file(path)
    scene, seeded = back.scene(), scene_from_seed(cfg, HELDOUT_SEED_BASE + 3)
    assert np.array_equal(scene.box_min_m, seeded.box_min_m)
    assert np.array_equal(scene.box_max_m, seeded.box_max_m)
    assert np.array_equal(scene.users_m, seeded.users_m) and back.config(cfg) == cfg
    a = evaluate(method, cfg, [3], workers=1, lower_bound=False)["scenarios"][0]
    b = evaluate_files(method, [path], cfg, workers=1, lower_bound=False)["scenarios"][0]
    drop = ("scenario", "file", "gu_seed")
    assert {k: v for k, v in b.items() if k not in drop} == {
        k: v for k, v in a.items() if k != "scenario"
    }


def test_gu_draws_follow_the_generator_rules_and_the_seed(tmp_path):
    sf = load_scene_file("helsinki")
    cfg = Config()
    a, b, c = (draw_users(sf, cfg, 12, s) for s in (4, 4, 5))
    assert np.array_equal(a.users_m, b.users_m) and not np.array_equal(a.users_m, c.users_m)
    lo, hi = a.boxes()
    clear = cfg.city.gu_building_clearance_m
    for x, y in a.users_m:
        gap = np.maximum(np.maximum(lo[:, :2] - [x, y], [x, y] - hi[:, :2]), 0)
        assert np.hypot(gap[:, 0], gap[:, 1]).min() >= clear
    assert len(a.users_m) == 12 and a.source["gu_seed"] == 4


# -- footprints ----------------------------------------------------------------------
def _random_polygon(rng, centre, radius):
    """A random valid star-shaped polygon, sometimes with a hole."""
    while not (poly := _star(rng, centre, radius)).is_valid:
        pass
    return poly


def _star(rng, centre, radius):
    n = rng.integers(5, 12)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = radius * rng.uniform(0.4, 1.0, n)
    outer = np.column_stack([centre[0] + r * np.cos(angles), centre[1] + r * np.sin(angles)])
    holes = []
    if rng.uniform() < 0.5:
        hole = Point(centre).buffer(0.25 * r.min(), quad_segs=3)
        holes = [list(hole.exterior.coords)]
    return polygon(outer.tolist(), holes)


def _in_boxes(xy, lo, hi):
    return np.any(
        (xy[:, None, 0] >= lo[None, :, 0])
        & (xy[:, None, 0] <= hi[None, :, 0])
        & (xy[:, None, 1] >= lo[None, :, 1])
        & (xy[:, None, 1] <= hi[None, :, 1]),
        axis=1,
    )


def test_footprint_boxes_cover_the_polygon_and_stay_within_one_cell_of_it():
    rng = np.random.default_rng(0)
    cell = 5.0
    for _ in range(20):
        poly = _random_polygon(rng, rng.uniform(60, 140, 2), rng.uniform(10, 50))
        lo, hi = footprint_boxes(poly, 30.0, cell)
        assert np.all(lo[:, 2] == 0) and np.all(hi[:, 2] == 30.0)
        pts = rng.uniform(0, 200, (4000, 2))
        inside_poly = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
        inside_boxes = _in_boxes(pts, lo, hi)
        assert np.all(inside_boxes[inside_poly])  # the boxes contain the polygon
        dist = shapely.distance(poly, shapely.points(pts[inside_boxes]))
        assert dist.max() <= math.sqrt(2) * cell + 1e-9  # and lie within one cell of it
        union = shapely.union_all(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
        assert union.area >= poly.area - 1e-6
        for _ in range(30):  # a segment at 10 m that meets the polygon meets the boxes
            p, q = rng.uniform(0, 200, 2), rng.uniform(0, 200, 2)
            if LineString([p, q]).intersects(poly):
                hit = segments_hit_boxes([*p, 10.0], [*q, 10.0], lo, hi)
                assert hit.any()


def test_a_rectangle_stays_one_exact_box():
    lo, hi = footprint_boxes(polygon([(1.5, 2.25), (11, 2.25), (11, 7), (1.5, 7)]), 5.0, 10.0)
    assert lo.tolist() == [[1.5, 2.25, 0.0]] and hi.tolist() == [[11.0, 7.0, 5.0]]


def test_merged_cells_cover_exactly_the_positive_cells():
    rng = np.random.default_rng(1)
    h = np.where(rng.uniform(size=(17, 13)) < 0.4, rng.choice([10.0, 20.0], (17, 13)), 0.0)
    lo, hi = merge_cells(h, 2.0, 3.0, (5.0, 7.0))
    ii, jj = np.meshgrid(np.arange(17), np.arange(13), indexing="ij")
    centres = np.column_stack([5 + 2 * ii.ravel() + 1, 7 + 3 * jj.ravel() + 1.5])
    covered = np.zeros(len(centres))
    for a, b in zip(lo, hi, strict=True):
        inside = np.all((centres >= a[:2]) & (centres <= b[:2]), axis=1)
        assert np.all(covered[inside] == 0)  # no cell twice
        covered[inside] = b[2]
    assert np.array_equal(covered, h.ravel())
    assert len(lo) < np.count_nonzero(h)


# -- validation ----------------------------------------------------------------------
def _doc(**changes):
    doc = export_generated(Config(), HELDOUT_SEED_BASE).to_json()
    for key, value in changes.items():
        doc[key] = value
    return doc


def _write(tmp_path, doc):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(doc))
    return path


def _box(b, **kw):
    return {**b, **kw}


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(version=7), r"unknown schema version 7"),
        (lambda d: d.update(schema="x"), r"schema 'x'"),
        (lambda d: d["buildings"][2].update(box_m=[950, 10, 1010, 50]), r"building 2 .*outside"),
        (lambda d: d["buildings"][1].update(height_m=-3), r"building 1 has height_m = -3"),
        (lambda d: d["users"][4].update(position_m=[1200, 10]), r"GU 4 .*outside the area"),
        (lambda d: d["users"][3].update(position_m=_centre(d["buildings"][0])), r"GU 3 .*inside"),
        (
            lambda d: d.update(uav_start_m=[*_centre(d["buildings"][0]), 20]),
            r"uav_start_m .*inside",
        ),
        (lambda d: d["users"][0].update(data_mbit=3.0), r"different data volumes"),
        (lambda d: d.update(users=[]), r"no users"),
        (
            lambda d: d["buildings"].append({"polygon_m": [[1, 1], [5, 5]], "height_m": 9}),
            r"at least 3",
        ),
    ],
)
def test_loading_names_what_is_wrong(tmp_path, change, message):
    doc = _doc()
    change(doc)
    with pytest.raises(SceneFileError, match=message):
        load_scene_file(_write(tmp_path, doc))


def _centre(building):
    x0, y0, x1, y1 = building["box_m"]
    return [(x0 + x1) / 2, (y0 + y1) / 2]


def test_a_missing_or_broken_file_is_a_clear_error(tmp_path):
    with pytest.raises(SceneFileError, match="no such file or shipped scene"):
        load_scene_file(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(SceneFileError, match="not readable JSON"):
        load_scene_file(tmp_path / "bad.json")


# -- GeoJSON --------------------------------------------------------------------------
LON0, LAT0 = 24.94, 60.17


def _lonlat(x_m, y_m):
    """Lon/lat of a point x_m east, y_m north of the reference (azimuthal equidistant:
    another projection than the import's, equal to it within 1e-4 over 1 km)."""
    from pyproj import Transformer

    aeqd = f"+proj=aeqd +lat_0={LAT0} +lon_0={LON0} +ellps=WGS84"
    return list(Transformer.from_crs(aeqd, "EPSG:4326", always_xy=True).transform(x_m, y_m))


def _feature(ring_m, **props):
    ring = [_lonlat(x, y) for x, y in ring_m]
    return {
        "type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [ring + ring[:1]]},
        "properties": props,
    }


def _point(x, y, **props):
    return {
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": _lonlat(x, y)},
        "properties": props,
    }


def test_geojson_import_heights_projection_window_and_defaults():
    l_shape = [(0, 0), (100, 0), (100, 40), (40, 40), (40, 100), (0, 100)]
    features = [
        _feature(l_shape, height="21.5 m"),
        _feature([(200, 0), (260, 0), (260, 60), (200, 60)], **{"building:levels": 4}),
        _feature([(300, 300), (330, 300), (330, 330)]),
        _point(150, 150),
        _point(20, 20),  # inside the L: dropped
        _point(-500, 0, role="bs"),  # outside the window: the default BS is used
    ]
    options = ImportOptions(origin=(-10, -10), size=(400, 400), reference=(LON0, LAT0))
    sf = import_features(features, Config(), options, {"kind": "geojson"})
    heights = sorted(b["height_m"] for b in sf.buildings)
    assert heights == [FALLBACK_HEIGHT_M, 4 * STOREY_M, 21.5]
    l_poly = polygon(sf.buildings[0]["polygon_m"])
    assert l_poly.area == pytest.approx(100 * 100 - 60 * 60, rel=1e-3)  # projected metres
    assert l_poly.bounds[0] == pytest.approx(10, abs=0.5)  # shifted by the window origin
    assert sf.users_m.shape == (1, 2) and np.allclose(sf.users_m, [[160, 160]], atol=0.5)
    assert sf.source["heights"] == {"height": 1, "levels": 1, "fallback": 1}
    # the default start (10, 10, 20) lies inside the L (its corner at 10, 10): moved off
    assert "uav_start" in sf.source["moved"]
    lo, hi = sf.boxes()
    start = np.array(sf.uav_start_m)
    margin = Config().uav.clearance_m
    assert not np.any(np.all((start >= lo - margin) & (start <= hi + margin), axis=1))


def test_a_geojson_window_without_buildings_is_an_error():
    features = [_feature([(0, 0), (10, 0), (10, 10)])]
    options = ImportOptions(origin=(5000, 5000), size=(100, 100), reference=(LON0, LAT0))
    with pytest.raises(SceneFileError, match="no building inside the window"):
        import_features(features, Config(), options, {"kind": "geojson"})


def _square_in(crs: str, side_m: float = 100.0) -> list[list[float]]:
    """A square of ``side_m`` ground metres about (LON0, LAT0), as a ring in ``crs``."""
    from pyproj import Transformer

    to = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    h = side_m / 2
    ring = [to.transform(*_lonlat(x, y)) for x, y in ((-h, -h), (h, -h), (h, h), (-h, h))]
    return [list(p) for p in ring + ring[:1]]


def _crs_file(tmp_path, ring, member=None) -> Path:
    """A GeoJSON of one 20 m building on ``ring`` with the collection's crs ``member``."""
    doc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"height": 20},
                "geometry": {"type": "Polygon", "coordinates": [ring]},
            }
        ],
    }
    path = tmp_path / "crs.geojson"
    path.write_text(json.dumps(doc | ({"crs": member} if member else {})))
    return path


def _footprint_m(path, **options) -> tuple[shapely.Polygon, dict]:
    """The one footprint [m] of ``path`` imported (read_geojson, import_features), its source."""
    from skytwin.scenes.geojson import read_geojson

    opts = ImportOptions(**options)
    sf = import_features(read_geojson(path), Config(), opts, {"kind": "geojson"})
    assert len(sf.buildings) == 1
    return polygon(sf.buildings[0]["polygon_m"]), sf.source


def _name(text: str) -> dict:
    return {"type": "name", "properties": {"name": text}}


def test_a_projected_crs_member_is_reprojected_to_ground_metres(tmp_path):
    """A 100 m square near 60 N written in Web-Mercator metres reads back as 100 m."""
    mercator = _square_in("EPSG:3857")
    path = _crs_file(tmp_path, mercator, _name("urn:ogc:def:crs:EPSG::3857"))
    poly, source = _footprint_m(path)
    x0, y0, x1, y1 = poly.bounds
    assert x1 - x0 == pytest.approx(100, rel=0.01) and y1 - y0 == pytest.approx(100, rel=0.01)
    assert poly.area == pytest.approx(100 * 100, rel=0.01)
    assert source["crs"] == "lonlat" and source["crs_member"] == "urn:ogc:def:crs:EPSG::3857"
    # the old reading, the member ignored: Mercator metres are 1 / cos(60 deg) = 2x ground
    ignored, _ = _footprint_m(_crs_file(tmp_path, mercator))
    assert ignored.bounds[2] - ignored.bounds[0] == pytest.approx(200, rel=0.02)
    # a UTM zone (its own scale, 0.9996 on the central meridian) reads the same
    utm, _ = _footprint_m(_crs_file(tmp_path, _square_in("EPSG:32635"), _name("EPSG:32635")))
    assert utm.area == pytest.approx(100 * 100, rel=0.01)


def test_a_geographic_crs_member_reads_as_lonlat(tmp_path):
    ring = _square_in("EPSG:4326")
    plain, _ = _footprint_m(_crs_file(tmp_path, ring))
    for member in (
        _name("urn:ogc:def:crs:OGC:1.3:CRS84"),
        {"type": "EPSG", "properties": {"code": 4326}},
    ):
        declared, source = _footprint_m(_crs_file(tmp_path, ring, member))
        assert declared.equals_exact(plain, 1e-9) and source["crs"] == "lonlat"
    with pytest.raises(SceneFileError, match="contradicts the GeoJSON's crs member 'EPSG:4326'"):
        _footprint_m(_crs_file(tmp_path, ring, _name("EPSG:4326")), crs="metric")


@pytest.mark.parametrize(
    ("member", "message"),
    [
        (_name("EPSG:999999"), "crs 'EPSG:999999' of the GeoJSON is unknown"),
        (_name("urn:ogc:def:crs:FOO::x"), "crs 'urn:ogc:def:crs:FOO::x' of the GeoJSON"),
        (_name("EPSG:4978"), "crs 'EPSG:4978' of the GeoJSON is a Geocentric CRS"),
        ({"type": "link", "properties": {"href": "x.wkt"}}, 'crs member {"type": "link"'),
        ("EPSG:3857", 'crs member "EPSG:3857" is not readable'),
    ],
)
def test_an_unknown_or_unreadable_crs_member_is_refused(tmp_path, member, message):
    path = _crs_file(tmp_path, _square_in("EPSG:3857"), member)
    with pytest.raises(SceneFileError, match=re.escape(message)):
        _footprint_m(path)


# -- OSM and the shipped scene --------------------------------------------------------
def test_the_shipped_real_scene_is_the_osm_import_of_the_sample_extract():
    pytest.importorskip("osmium")
    from skytwin.scenes.osm import ATTRIBUTION, read_osm_buildings

    features = read_osm_buildings(DATA / "helsinki.osm.pbf")
    sf = import_features(
        features,
        Config(),
        ImportOptions(attribution=ATTRIBUTION),
        {"kind": "osm", "file": "helsinki.osm.pbf"},
    )
    shipped = json.loads(shipped_scenes()["helsinki"].read_text())
    assert sf.to_json() == shipped
    assert (
        len(sf.buildings) >= 200
        and "OpenStreetMap contributors" in shipped["source"]["attribution"]
    )


def test_a_learned_policy_refuses_an_area_it_was_not_trained_on():
    method = get_method("dt-td3-ego-mix")
    cfg = Config().override({"area.size_x_m": 800.0})
    with pytest.raises(MethodError, match=r"trained on a 1000 x 1000 x 150 m .* 800 x 1000"):
        load_policy(method, cfg)
    load_policy(get_method("planner-twin"), cfg)  # planners fly any area


def test_the_scene_commands_export_show_and_fly(tmp_path):
    from PIL import Image
    from typer.testing import CliRunner

    from skytwin.jobs.cli import app

    runner = CliRunner()
    city = tmp_path / "c.json"
    res = runner.invoke(app, ["scene", "export", "--seed", "1000003", "--out", str(city)])
    assert res.exit_code == 0 and "8 buildings, 10 GUs" in res.output
    png = tmp_path / "c.png"
    res = runner.invoke(app, ["scene", "show", str(city), "--out", str(png)])
    assert res.exit_code == 0 and "generator seed 1000003" in res.output
    assert Image.open(png).size[0] > 300
    res = runner.invoke(
        app, ["evaluate", "--method", "planner-twin", "--scenes", str(city), "--workers", "1"]
    )
    assert res.exit_code == 0 and "1 missions, completion 100%" in res.output
    again = runner.invoke(app, ["scene", "export", "--seed", "1", "--out", str(city)])
    assert again.exit_code == 2 and "not overwritten" in again.stderr
