"""The ray-traced check (skytwin.radio.raytrace) against closed forms; skips without the extra."""

import math

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.radio.raytrace import boxes_ply, report, write_mitsuba_scene
from skytwin.world.scene import Scene

SCENE = Scene(
    box_min_m=np.array([[100.0, 100.0, 0.0]]),
    box_max_m=np.array([[150.0, 150.0, 60.0]]),
    users_m=np.array([[200.0, 200.0, 0.0], [300.0, 120.0, 0.0]]),
)


def test_the_ply_of_a_box_has_its_corners_and_twelve_triangles(tmp_path):
    text = boxes_ply(tmp_path / "b.ply", [(1.0, 2.0, 0.0)], [(3.0, 5.0, 7.0)]).read_text()
    head, body = text.split("end_header\n")
    assert "element vertex 8" in head and "element face 12" in head
    rows = body.splitlines()
    corners = {tuple(map(float, r.split())) for r in rows[:8]}
    assert corners == {(x, y, z) for x in (1, 3) for y in (2, 5) for z in (0, 7)}
    assert all(r.startswith("3 ") for r in rows[8:])


def test_the_mitsuba_scene_names_meshes_and_materials_apart(tmp_path):
    xml = write_mitsuba_scene(SCENE, (1000.0, 1000.0), tmp_path).read_text()
    import re

    ids = re.findall(r'<(?:bsdf|shape) [^>]*id="([^"]+)"', xml)  # definitions, not refs
    assert len(ids) == 4
    stripped = [i.removeprefix("mesh-").removeprefix("mat-") for i in ids]
    assert len(set(stripped)) == len(stripped)  # Sionna strips the prefixes
    assert (tmp_path / "blocks.ply").is_file() and (tmp_path / "terrain.ply").is_file()


def test_the_report_of_hand_made_links():
    """Two GU links (LoS +1 dB, NLoS 30 dB over free space) and one BS link."""
    cfg = Config()
    fspl = 20 * math.log10(200.0) + 20 * math.log10(4 * math.pi * 2e9 / 299_792_458.0)
    links = {
        "kind": np.array(["bs", "gu", "gu"]),
        "uav": np.array([0, 0, 0]),
        "distance_m": np.array([100.0, 200.0, 200.0]),
        "los": np.array([True, True, False]),
        "gain_db": np.array([-80.0, -(fspl + 0.1), -(fspl + 21.0)]),
        "rt_gain_db": np.array([-81.0, -(fspl + 0.1) + 1.0, -(fspl + 30.0)]),
        "rt_los": np.array([True, True, False]),
    }
    got = report(links, cfg)
    assert got["los_agreement"] == 1.0 and got["bs_los_share"] == 1.0
    assert got["los_gain_diff"]["mean_db"] == pytest.approx(1.0)
    assert got["nlos_gain_diff"]["mean_db"] == pytest.approx(-9.0)
    assert got["nlos_excess_db"]["mean_db"] == pytest.approx(30.0)
    assert got["bs_gain_diff"]["mean_db"] == pytest.approx(-1.0)


def test_traced_los_links_match_the_geometry_and_friis():
    """A LoS link over the ground: the ray tracer's LoS path alone is Friis to 1e-3 dB;
    the building's shadow is NLoS for both."""
    import tempfile
    from pathlib import Path

    from skytwin.radio.raytrace import RayTracerMissingError, _sionna, trace

    try:
        _sionna()  # the extra, and Dr.Jit's LLVM on a CPU
    except RayTracerMissingError as err:
        pytest.skip(f"the optional extra rt cannot run here: {err}")

    with tempfile.TemporaryDirectory() as tmp:
        xml = write_mitsuba_scene(SCENE, (1000.0, 1000.0), Path(tmp))
        tx = np.array([[50.0, 50.0, 80.0]])
        rx = np.array([[200.0, 200.0, 1.5], [300.0, 20.0, 1.5]])
        gain, los = trace(xml, tx, rx, 2e9, max_depth=0, samples=10_000)
    assert los[:, 0].tolist() == [False, True]
    d = math.dist(tx[0], rx[1])
    friis = -(20 * math.log10(d) + 20 * math.log10(4 * math.pi * 2e9 / 299_792_458.0))
    assert gain[1, 0] == pytest.approx(friis, abs=1e-3)
    assert gain[0, 0] == -np.inf  # depth 0: no reflection, no diffraction into the shadow


def test_without_the_extra_the_command_says_how_to_install_it(monkeypatch, tmp_path):
    import sys

    from typer.testing import CliRunner

    from skytwin.jobs.cli import app

    monkeypatch.setitem(sys.modules, "sionna.rt", None)  # import sionna.rt fails
    got = CliRunner().invoke(
        app, ["radio", "check", "--positions", "1", "--out", str(tmp_path / "o")]
    )
    assert got.exit_code == 2
    assert "optional extra" in got.output and "libllvm19" in got.output
    assert "Traceback" not in got.output
