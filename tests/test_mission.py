"""One mission: every promised file, metrics consistent with the env, the GIF."""

import json
import re

import numpy as np
import pytest
from PIL import Image

from skytwin.agents import save_policy
from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.jobs.mission import MISSION_SEED_BASE, run_mission, summary_line
from skytwin.methods import MethodError, get_method

FILES = (
    "trajectory_2d.png", "trajectory_3d.png", "twin_map.png", "metrics.json", "flight.csv",
    "replay.npz",
)  # fmt: skip


@pytest.fixture(scope="module")
def ego_policy(tmp_path_factory):
    from skytwin.agents.td3 import TD3Agent

    env = make_env(get_method("dt-td3-ego"), Config())
    agent = TD3Agent(env.observation_space, env.action_space, preset="mlp", seed=1)
    path = tmp_path_factory.mktemp("pol") / "ego.pt"
    return save_policy(agent, path, {})


def test_mission_writes_every_file_and_gif(tmp_path, ego_policy, capsys):
    cfg = Config().override({"slot.max_slots": 12, "mission.n_users": 3})
    result = run_mission("dt-td3-ego", 4, tmp_path, True, ego_policy, cfg)
    for name in (*FILES, "mission.gif"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert set(result["files"]) == {*FILES, "mission.gif"}
    gif = Image.open(tmp_path / "mission.gif")
    assert gif.n_frames >= 2
    progress = capsys.readouterr().err  # the GIF's frames, drawn one by one
    assert "drawing mission.gif: 100%" in progress
    assert re.search(r" (\d+)/\1 \[", progress)  # every frame of the bar drawn
    for name in FILES[:3]:
        w, h = Image.open(tmp_path / name).size
        assert w > 200 and h > 200
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(result))
    m = saved["metrics"]
    assert saved["scene_seed"] == MISSION_SEED_BASE + 4 and saved["shield"] == "twin"
    assert m["slots"] <= 12 and 0 <= m["gus_served"] <= 3
    assert sorted(saved["schedule"]) == [0, 1, 2]
    assert m["completed"] == (m["gus_served"] == 3 and m["crashes"] == 0)
    assert 0 < saved["twin_cells_known_share"] <= 1


def test_same_seed_same_mission(tmp_path, ego_policy):
    cfg = Config().override({"slot.max_slots": 8})
    a = run_mission("dt-td3-ego", 1, tmp_path / "a", False, ego_policy, cfg)
    b = run_mission("dt-td3-ego", 1, tmp_path / "b", False, ego_policy, cfg)
    assert a["metrics"] == b["metrics"]
    assert not (tmp_path / "a" / "mission.gif").exists()


def test_summary_line():
    done = {
        "completed": True,
        "mission_time_s": 60.0,
        "slots": 50,
        "gus_served": 10,
        "averted_collisions": 2,
        "crashes": 0,
        "path_length_m": 2000.0,
    }
    line = summary_line("dt-td3", 3, done)
    assert "completed in 60.0 s (50 slots)" in line and "crashes 0" in line
    failed = done | {"completed": False, "mission_time_s": None, "slots": 500}
    assert "NOT completed after 500 slots" in summary_line("td3", 3, failed)


def test_mission_errors(tmp_path):
    with pytest.raises(MethodError, match="unknown method"):
        run_mission("nope", out=tmp_path)
    with pytest.raises(MethodError, match="no such file"):
        run_mission("dt-td3", out=tmp_path, policy_path=tmp_path / "missing.pt")
    assert not np.any([p.exists() for p in (tmp_path / f for f in FILES)])


def test_the_pictures_draw_each_slots_served_state():
    """served_at(frame) grows from none to the final served set; the recorder's slots
    agree with the simulator's service log, slot by slot."""
    from skytwin.agents.policies import load_policy
    from skytwin.replay import Recorder, mission_record
    from skytwin.rollout import fly
    from skytwin.world.city import scene_from_seed

    method, cfg = get_method("scripted-ego-safe"), Config()
    env, recorder = make_env(method, cfg), Recorder(keep_frames=False)
    served_log = []

    def on_step(e):
        recorder(e)
        served_log.append(np.asarray(e.unwrapped.sim.served, dtype=bool).copy())

    metrics = fly(env, load_policy(method, cfg), scene_from_seed(cfg, 5), seed=5, on_step=on_step)
    rec = mission_record(env, metrics, served_slot=recorder.served_slot)
    assert not rec.served_at(0).any() and metrics["gus_served"] > 0
    for frame, served in enumerate(served_log):
        assert (rec.served_at(frame) == served).all(), frame
    assert (rec.served_at(len(rec.trail_m)) == rec.served).all()


def test_height_labels_go_on_the_tallest_buildings_one_per_place():
    import numpy as np

    from skytwin.plot import LABEL_SPACING_M, labelled_boxes

    lo = np.array([[0, 0, 0], [5, 0, 0], [300, 0, 0], [600, 0, 0]], dtype=float)
    hi = lo + np.array([[20, 20, 50], [20, 20, 90], [20, 20, 70], [20, 20, 10]], dtype=float)
    assert labelled_boxes(lo, hi, n=2) == [1, 2]  # box 0 is 5 m from box 1: one label there
    assert labelled_boxes(lo, hi) == [1, 2, 3] and LABEL_SPACING_M > 5


def test_mission_writes_the_flight_as_data(tmp_path):
    import csv

    from skytwin.jobs.mission import FLIGHT_COLUMNS, run_mission

    result = run_mission("scripted-ego-safe", 0, tmp_path)
    with (tmp_path / "flight.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == FLIGHT_COLUMNS and len(rows) == result["metrics"]["slots"]
    assert [int(r["slot"]) for r in rows] == list(range(1, len(rows) + 1))
    served = {int(r["served_gu"]) for r in rows} - {-1}
    assert len(served) == result["metrics"]["gus_served"]


def test_metrics_name_shipped_files_relative_to_the_checkout(tmp_path):
    """No absolute path of the machine that flew it (as evaluate records them)."""
    from skytwin.paths import source_root

    cfg = Config().override({"slot.max_slots": 3})
    result = run_mission("dt-td3-ego-mix", 0, tmp_path, cfg=cfg)
    assert result["policy"] == "models/dt-td3-ego-mix.pt"
    assert (source_root() / result["policy"]).is_file()
    assert str(source_root()) not in (tmp_path / "metrics.json").read_text()
