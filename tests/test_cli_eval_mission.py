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
    """Every learned method of the registry has a small policy and its training record.

    The fair trial's one-change variants (``Method.one_change``) are registered to be
    trained; until a run of one is shipped, flying it is a clear error (tested below).
    """
    from skytwin.methods import LEARNED, METHODS

    for name in LEARNED:
        waits = METHODS[name].one_change or "energy" in METHODS[name].tags
        if waits and not (MODELS_DIR / f"{name}.pt").exists():
            continue
        assert (MODELS_DIR / f"{name}.pt").stat().st_size < 5 * 2**20, name
        record = json.loads((MODELS_DIR / f"{name}.json").read_text())
        assert {"config", "seed", "steps", "episodes", "wall_time_s"} <= set(record)


def test_a_variant_not_yet_trained_is_a_clear_error(tmp_path):
    from skytwin.methods import METHODS

    untrained = [
        n for n, m in METHODS.items() if m.one_change and not m.default_policy_path.exists()
    ]
    if not untrained:
        pytest.skip("every one-change variant has a shipped policy")
    args = ["evaluate", "--method", untrained[0], "--seeds", "0:1", "--workers", "1"]
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 2 and "Traceback" not in result.output, result.output
    assert untrained[0] in result.output and "skytwin train" in result.output, result.output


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

    from skytwin.jobs.cli_missions import _METHOD_HELP
    from skytwin.jobs.cli_train import _LEARNED_HELP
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


EVAL_SCRIPTED = ["evaluate", "--method", "scripted", "--workers", "1"]


def test_progress_lines_go_to_stderr_when_it_is_not_a_terminal():
    result = RUNNER.invoke(app, [*EVAL_SCRIPTED, "--seeds", "0:3"])
    assert result.exit_code == 0, result.output
    lines = [line.split(",")[0] for line in result.stderr.splitlines()]
    assert lines == [f"evaluate scripted: {i}/3 missions ({i / 3:.0%})" for i in (1, 2, 3)]
    assert "missions (" not in result.stdout  # stdout holds the result alone


def _ctrl_c_after(monkeypatch, missions: int) -> None:
    """Make the mission after the first ``missions`` raise KeyboardInterrupt (as Ctrl-C)."""
    from skytwin import evaluate as ev

    fly, flown = ev._Flyer.__call__, []

    def ctrl_c(self, task):
        if len(flown) == missions:
            raise KeyboardInterrupt
        flown.append(task)
        return fly(self, task)

    monkeypatch.setattr(ev._Flyer, "__call__", ctrl_c)


def test_ctrl_c_keeps_the_missions_flown_beside_the_json(tmp_path, monkeypatch):
    from skytwin.config import from_dict
    from skytwin.evaluate import evaluate

    out = tmp_path / "x" / "ev.json"
    out.parent.mkdir()
    out.write_text("a finished evaluation\n")
    _ctrl_c_after(monkeypatch, 3)
    result = RUNNER.invoke(app, [*EVAL_SCRIPTED, "--seeds", "0:10", "--json", str(out)])
    assert result.exit_code == 130, result.output
    kept = tmp_path / "x" / "ev.partial.json"
    assert result.stderr.splitlines()[-1] == (
        f"evaluate scripted: interrupted after 3 of 10 missions; the 3 flown are kept in {kept} "
        "(partial)"
    )
    assert result.stdout == "" and "Traceback" not in result.output
    assert out.read_text() == "a finished evaluation\n"  # never overwritten by a partial
    data = json.loads(kept.read_text())
    assert (data["partial"], data["missions_done"], data["missions_planned"]) == (True, 3, 10)
    assert data["aggregate"]["missions"] == 3
    monkeypatch.undo()
    whole = evaluate("scripted", from_dict(data["config"]), range(3), workers=1)
    assert data["scenarios"] == whole["scenarios"]  # the rows of the missions flown


def test_ctrl_c_without_json_or_before_a_mission_says_so_in_one_line(tmp_path, monkeypatch):
    _ctrl_c_after(monkeypatch, 2)
    result = RUNNER.invoke(app, [*EVAL_SCRIPTED, "--seeds", "0:5"])
    assert result.exit_code == 130
    assert result.stderr.splitlines()[-1] == "evaluate scripted: interrupted after 2 of 5 missions"
    monkeypatch.undo()
    _ctrl_c_after(monkeypatch, 0)
    out = tmp_path / "ev.json"
    result = RUNNER.invoke(app, [*EVAL_SCRIPTED, "--seeds", "0:5", "--json", str(out)])
    assert result.exit_code == 130
    assert result.stderr.splitlines() == ["evaluate scripted: interrupted after 0 of 5 missions"]
    assert list(tmp_path.iterdir()) == []  # nothing flown, nothing written


def _as_from_a_shell() -> None:
    """The child's Ctrl-C as a shell starts a job: SIGINT neither ignored nor blocked.

    A child inherits both from the test process, which is not a terminal's: in the full
    suite the command sometimes flew all 100 missions through the signal.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def test_ctrl_c_on_the_process_group_stops_the_pool_without_a_traceback(tmp_path):
    """As a terminal's Ctrl-C: SIGINT to the command and its pool workers at once.

    A planner (about a second a mission) rather than a fixed action (a tenth): on a loaded
    machine the 100 fixed-action missions could all be flown before the signal arrived.
    """
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / "ev.json"
    command = "from skytwin.jobs.cli import main; main()"
    args = ["evaluate", "--method", "planner-twin", "--seeds", "0:100", "--workers", "2"]
    proc = subprocess.Popen(
        [sys.executable, "-c", command, *args, "--json", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
        preexec_fn=_as_from_a_shell,
        env=os.environ | {"OMP_NUM_THREADS": "1"},
    )
    first = proc.stderr.readline()  # the first progress line: missions are flying
    assert "missions (" in first, first
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and stdout == ""
    data = json.loads((tmp_path / "ev.partial.json").read_text())
    assert 1 <= data["missions_done"] < 100 == data["missions_planned"]
    assert stderr.splitlines()[-1] == (
        f"evaluate planner-twin: interrupted after {data['missions_done']} of 100 missions; the "
        f"{data['missions_done']} flown are kept in {tmp_path / 'ev.partial.json'} (partial)"
    )
    assert len(data["scenarios"]) == data["missions_done"] and not out.exists()


def test_ctrl_c_during_runs_keeps_the_runs_flown(tmp_path, monkeypatch):
    from skytwin.learning.seed_runs import run_policies

    shipped = run_policies("dt-td3-ego-mix", MODELS_DIR)
    out = tmp_path / "runs.json"
    _ctrl_c_after(monkeypatch, 3)  # run 0's two cities, then one of run 1's
    args = ["evaluate", "--method", "dt-td3-ego-mix", "--runs", "all", "--seeds", "0:2"]
    result = RUNNER.invoke(app, [*args, "--workers", "1", "--json", str(out)])
    assert result.exit_code == 130, result.output
    data = json.loads((tmp_path / "runs.partial.json").read_text())
    assert (data["missions_done"], data["missions_planned"]) == (3, 2 * len(shipped))
    first, second = sorted(shipped)[:2]
    assert {k: len(r["scenarios"]) for k, r in data["runs"].items()} == {
        str(first): 2,
        str(second): 1,
    }
    assert data["partial"] is True and not out.exists()
    assert result.stderr.splitlines()[-1].startswith(
        f"evaluate dt-td3-ego-mix: interrupted after 3 of {2 * len(shipped)} missions; the 3 "
        "flown are kept in"
    )


def test_a_share_short_of_all_never_reads_100_percent():
    from skytwin.jobs.cli_missions import share_text

    assert [share_text(x) for x in (0.995, 1.0, 0.0, 0.004, 0.5)] == [
        "99.5%",
        "100%",
        "0%",
        "0.4%",
        "50%",
    ]
