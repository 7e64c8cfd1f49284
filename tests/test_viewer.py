"""The mission viewer without a browser: the replay every mission writes, the page's
frames, GUs and twin against the mission's own record, and ``skytwin view``."""

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from skytwin.jobs.cli import app
from skytwin.replay import FLIGHT_COLUMNS, load_replay, save_replay
from skytwin.viewer import (
    DIV_ID,
    PAGE_FILE,
    SERVED_COLOR,
    TwinCells,
    frame_slots,
    mission_figure,
    slot_step,
    slot_text,
)

RUNNER = CliRunner()
SHORT = ["--seed", "3", "--set", "slot.max_slots=24", "--set", "mission.n_users=3"]
"""City 3, 24 slots: 2 of 3 GUs served, 49 building cells sensed (a second or so to fly)."""


def _fly(out, *extra):
    args = ["mission", "--method", "scripted-ego-safe", "--out", str(out), *SHORT, *extra]
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 0, result.output
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    out = tmp_path_factory.mktemp("viewer") / "run"
    return out, _fly(out, "--html")


def page_frames(html: str) -> list[dict]:
    """The frames a page hands to ``Plotly.addFrames`` (read back from the HTML)."""
    start = html.index(f"Plotly.addFrames('{DIV_ID}', ") + len(f"Plotly.addFrames('{DIV_ID}', ")
    return json.JSONDecoder().raw_decode(html[start:])[0]


def test_the_page_is_offline_and_has_a_frame_per_slot(mission):
    out, result = mission
    assert {"replay.npz", PAGE_FILE} <= set(result["files"])
    html = (out / PAGE_FILE).read_text()
    assert "plotly.js v" in html and len(html) > 2_000_000  # the library itself, embedded
    assert '<script src="http' not in html and f'id="{DIV_ID}"' in html
    slots = frame_slots(result["metrics"]["slots"])
    assert slots == list(range(result["metrics"]["slots"] + 1))  # a short mission: every slot
    assert [f["name"] for f in page_frames(html)] == [str(t) for t in slots]
    assert "a frame every" not in html


def test_the_last_frame_serves_the_missions_gus(mission):
    out, result = mission
    html = (out / PAGE_FILE).read_text()
    fig = mission_figure(load_replay(out / "replay.npz"))
    gus = next(i for i, t in enumerate(fig.data) if t.name.startswith("GU"))
    uav = next(i for i, t in enumerate(fig.data) if t.name == "UAV")
    frames = page_frames(html)
    first, last = (dict(zip(f["traces"], f["data"], strict=True)) for f in (frames[0], frames[-1]))
    assert last[gus]["marker"]["color"].count(SERVED_COLOR) == result["metrics"]["gus_served"]
    assert result["metrics"]["gus_served"] >= 1
    assert SERVED_COLOR not in first[gus]["marker"]["color"]
    with (out / "flight.csv").open() as f:
        end = list(csv.DictReader(f))[-1]
    drawn = [last[uav][axis][0] for axis in "xyz"]
    assert drawn == pytest.approx([float(end[c]) for c in ("x_m", "y_m", "z_m")], abs=1e-3)


def test_the_replay_agrees_with_flight_csv_and_metrics(mission):
    out, result = mission
    replay = load_replay(out / "replay.npz")
    with (out / "flight.csv").open() as f:
        rows = np.array([[float(v) for v in r] for r in list(csv.reader(f))[1:]])
    assert np.allclose(replay.flight[0], rows) and replay.n_slots == result["metrics"]["slots"]
    assert np.allclose(replay.trail_m[0, 1:], rows[:, 1:4])
    served = {int(g) for g in rows[:, FLIGHT_COLUMNS.index("served_gu")]} - {-1}
    assert served == set(np.flatnonzero(replay.served_slot >= 0))
    assert replay.known_at(replay.n_slots).mean() == pytest.approx(result["twin_cells_known_share"])
    assert (np.diff([replay.known_at(t).sum() for t in range(replay.n_slots + 1)]) >= 0).all()
    text = slot_text(replay, 0, 5)
    assert "slot 5" in text and "action:" in text and "m/s" in text


def test_save_and_load_are_inverse(mission, tmp_path):
    replay = load_replay(mission[0] / "replay.npz")
    again = load_replay(save_replay(replay, tmp_path / "r.npz"))
    for name in ("trail_m", "flight", "known_slot", "served_slot", "box_min_m"):
        assert np.array_equal(getattr(again, name), getattr(replay, name), equal_nan=True)
    assert again.title == replay.title and again.completed_slot == replay.completed_slot


def test_twin_cells_fill_in_and_merge_into_blocks(mission):
    replay = load_replay(mission[0] / "replay.npz")
    twin = TwinCells(replay)
    building = (replay.known_slot >= 0) & (replay.known_height_m > 0)
    assert twin.block == 1 and len(twin.cells) == building.sum() > 0
    for t in range(replay.n_slots + 1):  # slot by slot: a box for each cell known by then
        drawn = set((twin.faces_at(t) // 8).ravel().tolist())
        assert drawn == set(np.flatnonzero(twin.slot[tuple(twin.cells.T)] <= t).tolist()), t
    coarse = TwinCells(replay, max_cells=max(1, building.sum() // 5))
    assert coarse.block > 1 and len(coarse.cells) <= max(1, building.sum() // 5)
    assert coarse.height_m.max() == pytest.approx(replay.known_height_m[building].max())


def test_a_long_mission_gets_a_frame_every_k_slots():
    assert frame_slots(10) == list(range(11)) and slot_step(10) == 1
    slots = frame_slots(500, max_frames=120)
    assert len(slots) <= 120 and slots[0] == 0 and slots[-1] == 500
    assert set(np.diff(slots)[:-1]) == {slot_step(500, 120)} == {5}


def test_view_writes_the_page_of_a_mission_folder(mission, tmp_path):
    out, _ = mission
    page = tmp_path / "sub" / "page.html"
    result = RUNNER.invoke(app, ["view", str(out), "--out", str(page)])
    assert result.exit_code == 0, result.output
    assert page.read_text().count("plotly.js v") >= 1


def test_a_fleet_mission_writes_its_replay_and_page(tmp_path):
    result = _fly(tmp_path, "--uavs", "2", "--html")
    replay = load_replay(tmp_path / "replay.npz")
    assert replay.n_uavs == 2 and (tmp_path / PAGE_FILE).stat().st_size > 2_000_000
    assert int((replay.served_slot >= 0).sum()) == result["metrics"]["gus_served"]
    assert set(replay.gu_uav) <= {0, 1} and replay.trail_m.shape[1] == replay.n_slots + 1
    fig = mission_figure(replay)
    assert sum(t.name == "UAV path (colour: altitude)" for t in fig.data) == 2
