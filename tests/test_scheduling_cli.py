"""``skytwin schedule``: output, JSON, and exit code 2 on bad input."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from skytwin.config import Config
from skytwin.jobs.cli import app
from skytwin.scheduling import path_cost_m
from skytwin.world.city import scene_from_seed

runner = CliRunner()


def test_schedule_json_is_one_object_with_the_true_cost():
    res = runner.invoke(app, ["schedule", "--users", "9", "--seed", "4", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert sorted(out["order"]) == list(range(9)) and out["seconds"] >= 0
    cfg = Config().override({"mission.n_users": 9})
    users_m = scene_from_seed(cfg, 4).users_m
    cost = path_cost_m(users_m, np.asarray(cfg.uav.start_m), np.asarray(out["order"]))
    assert out["cost_m"] == pytest.approx(cost)


def test_schedule_exact_matches_and_text_output():
    args = ["schedule", "--users", "8", "--seed", "1", "--method"]
    exact = json.loads(runner.invoke(app, [*args, "exact", "--json"]).stdout)
    greedy = json.loads(runner.invoke(app, [*args, "greedy", "--json"]).stdout)
    assert exact["cost_m"] <= greedy["cost_m"] + 1e-9
    text = runner.invoke(app, [*args, "adaptive-sa+ls"])
    assert text.exit_code == 0 and "order:" in text.stdout and " m" in text.stdout
    assert "time:" in text.stdout


@pytest.mark.parametrize(
    "args, words",
    [
        (["--method", "tabu"], "tabu"),
        (["--users", "0"], "--users"),
        (["--users", "20", "--method", "exact"], "at most 16"),
    ],
)
def test_schedule_bad_input_exits_2_without_traceback(args, words):
    res = runner.invoke(app, ["schedule", *args])
    assert res.exit_code == 2
    assert words in res.output and "Traceback" not in res.output
