"""`skytwin evaluate` and `skytwin mission` with the shipped policies; exit code 2 on bad input."""

import json

import pytest
from typer.testing import CliRunner

from skytwin.jobs.cli import app
from skytwin.methods import DEFAULT_MISSION_METHOD, MODELS_DIR

RUNNER = CliRunner()
AGG = {
    "completion_rate",
    "mission_time_s_mean",
    "served_mean",
    "averted_mean",
    "crashes_total",
    "path_length_m_mean",
    "missions",
}


def test_shipped_policies_exist():
    """Every learned method of the registry has a small policy and its training record."""
    from skytwin.methods import LEARNED

    for name in LEARNED:
        assert (MODELS_DIR / f"{name}.pt").stat().st_size < 5 * 2**20, name
        record = json.loads((MODELS_DIR / f"{name}.json").read_text())
        assert {"config", "seed", "steps", "episodes", "wall_time_s"} <= set(record)


def test_evaluate_three_scenarios_json(tmp_path):
    out = tmp_path / "eval.json"
    args = ["evaluate", "--method", "dt-td3", "--seeds", "0:3", "--json", str(out)]
    result = RUNNER.invoke(app, [*args, "--workers", "1"])
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert set(data["aggregate"]) >= AGG and data["aggregate"]["missions"] == 3
    assert [s["scenario"] for s in data["scenarios"]] == [0, 1, 2]
    assert "dt-td3: 3 missions" in result.output


@pytest.mark.parametrize("method", [None, "dt-td3-ego-safe"])  # the default; make mission's
def test_mission_cli_with_shipped_policy(tmp_path, method):
    extra = ["--method", method] if method else []
    result = RUNNER.invoke(app, ["mission", "--out", str(tmp_path), *extra])
    assert result.exit_code == 0, result.output
    for name in ("trajectory_2d.png", "trajectory_3d.png", "twin_map.png", "metrics.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    flown = method or DEFAULT_MISSION_METHOD
    assert json.loads((tmp_path / "metrics.json").read_text())["method"] == flown
    assert f"{flown} mission on city 0" in result.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["evaluate", "--method", "sac"], "unknown method 'sac'"),
        (["evaluate", "--method", "dt-td3", "--policy", "no/such.pt"], "no such file"),
        (["evaluate", "--method", "dt-td3", "--buildings", "400", "--seeds", "0:1"], "building"),
        (["evaluate", "--method", "dt-td3", "--seeds", "5:2"], "A:B"),
        (["evaluate", "--method", "dt-td3", "--users", "0"], "n_users"),
        (
            ["evaluate", "--method", "dt-td3", "--buildings", "3", "--obstacle-ratio", "0.1"],
            "not both",
        ),
        (["mission", "--method", "ppo"], "unknown method 'ppo'"),
        (["mission", "--policy", "no/such.pt"], "no such file"),
    ],
)
def test_bad_input_exits_2_without_traceback(args, message):
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_method_help_names_every_registry_method():
    import re

    from skytwin.jobs.cli import _LEARNED_HELP, _METHOD_HELP
    from skytwin.methods import LEARNED, METHODS

    def words(text):
        return set(re.findall(r"[a-z0-9-]+", text))

    assert set(METHODS) <= words(_METHOD_HELP)
    assert set(LEARNED) <= words(_LEARNED_HELP)


def test_config_overrides_and_shield_are_used_and_recorded(tmp_path):
    out = tmp_path / "e.json"
    args = ["evaluate", "--method", "scripted-ego-safe", "--seeds", "0:2", "--workers", "1"]
    extra = ["--shield", "strict", "--set", "uav.v_max_mps=30", "--json", str(out)]
    assert RUNNER.invoke(app, [*args, *extra]).exit_code == 0
    data = json.loads(out.read_text())
    assert data["shield"] == "strict" and data["config"]["uav"]["v_max_mps"] == 30
    base = tmp_path / "b.json"
    assert RUNNER.invoke(app, [*args, "--json", str(base)]).exit_code == 0
    slower = json.loads(base.read_text())["scenarios"][0]["slots"]
    assert data["scenarios"][0]["slots"] > slower  # 30 m/s flies longer than 40 m/s
    mission = tmp_path / "m"
    margs = ["mission", "--method", "scripted-ego-safe", "--out", str(mission), "--set"]
    assert RUNNER.invoke(app, [*margs, "mission.n_users=4", "--shield", "snapshot"]).exit_code == 0
    metrics = json.loads((mission / "metrics.json").read_text())
    assert metrics["shield"] == "snapshot" and metrics["config"]["mission"]["n_users"] == 4
    assert len(metrics["schedule"]) == 4


def test_a_policy_flown_with_other_dynamics_warns_in_one_line():
    from typer.testing import CliRunner

    from skytwin.jobs.cli import app

    args = ["evaluate", "--method", "dt-td3-ego-mix", "--seeds", "0", "--workers", "1"]
    result = CliRunner().invoke(app, [*args, "--set", "uav.v_max_mps=30"])
    assert result.exit_code == 0
    warning = [line for line in result.stderr.splitlines() if line.startswith("warning: ")]
    assert len(warning) == 1 and "uav.v_max_mps 40 -> 30" in warning[0]
