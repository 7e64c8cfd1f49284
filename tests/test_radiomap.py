"""The ray-traced channel (skytwin.radio.radiomap): maps, their cache, the simulator's use.

Everything but the last test runs without the ray tracer, on hand-made maps written into
the cache under the keys a mission looks for.
"""

import math

import numpy as np
import pytest

from skytwin.config import Config, ConfigError
from skytwin.radio import radiomap
from skytwin.radio.channel import rate_bps
from skytwin.world.scene import Scene

SCENE = Scene(
    box_min_m=[[400.0, 400.0, 0.0]],
    box_max_m=[[500.0, 500.0, 60.0]],
    users_m=[[100.0, 100.0, 0.0], [150.0, 100.0, 0.0]],
)
CFG = Config().override({
    "radio.model": "raytraced", "radio.map_cell_m": 50.0, "radio.map_layer_m": 40.0,
    "radio.fading": False, "mission.n_users": 2,
})  # fmt: skip


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SKYTWIN_RADIOMAPS", str(tmp_path / "maps"))
    return tmp_path / "maps"


def test_the_layers_run_from_the_band_floor_to_its_ceiling():
    assert radiomap.layer_heights_m(CFG).tolist() == [10.0, 50.0, 90.0, 130.0, 140.0]
    even = CFG.override({"radio.map_layer_m": 10.0})
    assert radiomap.layer_heights_m(even).tolist() == list(np.arange(10.0, 141.0, 10.0))


def test_a_uav_reads_its_cell_and_interpolates_in_power_between_layers():
    gain = np.zeros((2, 3, 4))
    gain[0, 1, 2], gain[1, 1, 2] = 1e-8, 3e-8  # cell x in [100, 150), y in [50, 100)
    m = radiomap.RadioMap(gain, np.array([10.0, 50.0]), 50.0)
    assert m.gain_at((120.0, 60.0, 10.0)) == pytest.approx(1e-8)
    assert m.gain_at((149.9, 99.9, 40.0)) == pytest.approx(2.5e-8)  # 3/4 of the way up
    assert m.gain_at((120.0, 60.0, 200.0)) == pytest.approx(3e-8)  # above: the top layer
    assert m.gain_at((150.0, 60.0, 30.0)) == 0.0  # the next cell: no ray
    assert m.gain_at((-5.0, 1e4, 30.0)) == 0.0  # outside: the edge cell


def test_a_map_key_changes_with_everything_that_decides_the_map():
    params, city = radiomap.map_params(CFG), radiomap.city_hash(SCENE)
    base = radiomap.map_key(city, [1.0, 2.0, 1.5], params)
    assert base == radiomap.map_key(city, [1.0, 2.0, 1.5], dict(params))
    assert base != radiomap.map_key(city, [1.0, 2.5, 1.5], params)
    for key, value in (("samples", 7), ("depth", 3), ("cell_m", 10.0), ("carrier_hz", 3e9)):
        assert base != radiomap.map_key(city, [1.0, 2.0, 1.5], params | {key: value})
    assert radiomap.map_params(CFG, bs=True)["samples"] == CFG.radio.map_bs_samples
    taller = Scene(SCENE.box_min_m, SCENE.box_max_m + [0, 0, 1], SCENE.users_m)
    assert radiomap.city_hash(taller) != city


def test_a_saved_map_loads_back_and_another_format_is_traced_again(tmp_path):
    m = radiomap.RadioMap(np.full((2, 3, 4), 2e-9, np.float32), np.array([10.0, 50.0]), 50.0)
    path = radiomap.save_map(tmp_path / "a.npz", m, {"format": radiomap.FORMAT})
    back = radiomap.load_map(path)
    assert np.array_equal(back.gain, m.gain) and back.cell_m == 50.0
    assert not back.gain.flags.writeable  # shared between missions
    old = radiomap.save_map(tmp_path / "b.npz", m, {"format": radiomap.FORMAT + 1})
    assert radiomap.load_map(old) is None and radiomap.load_map(tmp_path / "none.npz") is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "b.npz"]  # no temp left


def test_a_clear_cell_no_ray_reached_gets_free_space_and_a_shadowed_one_nothing():
    from skytwin.radio.channel import free_space_loss_db

    heights = np.array([10.0])
    gain = np.zeros((1, 20, 20))  # 50 m cells over 1 km; the building spans cells 8-9
    gain[0, 0, 0] = 1e-7  # a ray reached this one: kept
    source = np.array([225.0, 225.0, 10.0])  # cell (4, 4)
    out = radiomap.fill_clear_cells(gain, source, heights, 50.0, SCENE, 2e9)
    assert out[0, 0, 0] == 1e-7
    far = np.array([475.0, 225.0, 10.0])  # cell (4, 9): clear, beside the building's row
    want = 10 ** (-free_space_loss_db(np.linalg.norm(far - source), 2e9) / 10)
    assert out[0, 4, 9] == pytest.approx(want, rel=1e-6)
    assert out[0, 12, 12] == 0.0  # behind the building (400-500 m, 60 m tall) from the source
    assert out[0, 8, 8] == 0.0  # inside it


def _cache_maps(cfg, scene, gains):
    """Write one constant map per source (BS first) where a mission will look."""
    city, heights = radiomap.city_hash(scene), radiomap.layer_heights_m(cfg)
    nx = ny = math.ceil(cfg.area.size_x_m / cfg.radio.map_cell_m)
    for i, (source, g) in enumerate(zip(radiomap.sources_m(scene, cfg), gains, strict=True)):
        params = radiomap.map_params(cfg, bs=i == 0)
        path = radiomap.cache_dir() / f"{radiomap.map_key(city, source, params)}.npz"
        m = radiomap.RadioMap(np.full((len(heights), ny, nx), g), heights, cfg.radio.map_cell_m)
        radiomap.save_map(path, m, params)


def test_the_simulator_serves_at_the_rate_of_the_cached_gains(cache):
    from skytwin.simulator import Simulator

    g_bs, g_uk = 1e-9, 1e-11
    _cache_maps(CFG, SCENE, [g_bs, g_uk, 0.0])  # GU 1 is out of every ray's reach
    sim = Simulator(CFG, SCENE, [0, 1], "twin", np.random.default_rng(0))
    radio = CFG.radio
    r_bu = float(rate_bps(radio.p_bs_dbm, -10 * math.log10(g_bs), 1.0, radio))
    r_uk = float(rate_bps(radio.p_uav_dbm, -10 * math.log10(g_uk), 1.0, radio))
    assert sim._rates_bps(0) == pytest.approx((r_bu, r_uk), rel=1e-6)
    assert sim._rates_bps(1) == (pytest.approx(r_bu, rel=1e-6), 0.0)
    twin = sim.fork()
    assert twin._traced is sim._traced  # a look-ahead reads the same maps, uncopied


def test_what_does_not_read_maps_refuses_the_ray_traced_channel():
    from skytwin.env.batch_world import BatchWorld

    with pytest.raises(ValueError, match="'raytraced' is not batched yet"):
        BatchWorld(CFG, 2, "twin")
    with pytest.raises(ConfigError, match="radio.model is 'raytraced'"):
        CFG.override({"radio.los": "probability"})


def test_a_traced_map_agrees_with_the_point_tracer_where_the_link_is_clear(cache, tmp_path):
    """Sionna RT's map of the BS (a Monte Carlo mean over each cell) against its exact
    paths at the cells' centres: within 3 dB at the median over LoS points."""
    from skytwin.radio.raytrace import RayTracerMissingError, _sionna, trace, write_mitsuba_scene

    try:
        _sionna()
    except RayTracerMissingError as err:
        pytest.skip(f"the optional extra rt cannot run here: {err}")
    cfg = CFG.override({"radio.map_samples": 100_000, "radio.map_layer_m": 130.0})
    channel = radiomap.channel_for(SCENE, cfg)
    assert len(list(cache.glob("*.npz"))) == 3  # the BS and both GUs, cached
    rng = np.random.default_rng(1)
    cells = rng.integers(0, 20, (25, 2))
    pts = np.column_stack([(cells + 0.5) * 50.0, np.full(25, 10.0)])
    xml = write_mitsuba_scene(SCENE, (1000.0, 1000.0), tmp_path / "scene")
    exact, los = trace(xml, radiomap.sources_m(SCENE, cfg)[:1], pts, 2e9, samples=100_000)
    mapped = np.array([10 * math.log10(max(channel.bs.gain_at(p), 1e-30)) for p in pts])
    diff = (mapped - exact[:, 0])[los[:, 0]]
    assert los.sum() >= 15 and abs(np.median(diff)) < 3.0


@pytest.mark.parametrize(
    "command", [["mission"], ["evaluate", "--method", "scripted", "--seeds", "0:1"]]
)
def test_a_map_to_trace_without_the_extra_exits_2_saying_how_to_install_it(
    cache, tmp_path, monkeypatch, command
):
    import sys

    from typer.testing import CliRunner

    from skytwin.jobs.cli import app

    monkeypatch.setitem(sys.modules, "sionna.rt", None)  # import sionna.rt fails
    args = [*command, "--set", "radio.model=raytraced"]
    args += ["--out", str(tmp_path / "m")] if command == ["mission"] else []
    got = CliRunner().invoke(app, args)
    assert got.exit_code == 2, got.output
    assert "optional extra" in got.output and "Traceback" not in got.output
