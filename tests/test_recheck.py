"""The behaviour comparison: discrete fields exactly, floats within a stated tolerance."""

import json
import math

from typer.testing import CliRunner

from skytwin.experiments.diagnostics.recheck import (
    REL_TOL,
    REL_TOL_LEARNED,
    compare_evaluation,
    describe,
    field_differences,
    tolerance_of,
    value_difference,
    within_tolerance,
)
from skytwin.jobs.cli import app

RUNNER = CliRunner()


def test_discrete_values_compare_exactly():
    assert value_difference(45, 45) == 0.0
    assert value_difference(45, 46) is None
    assert value_difference(True, False) is None
    assert value_difference(True, 1.0) is None  # a boolean is never a number here
    assert value_difference("a", "b") is None
    assert value_difference(None, None) == 0.0


def test_floats_compare_by_relative_difference():
    assert value_difference(2063.764313220978, 2063.7643117904663) < 1e-9
    assert math.isclose(value_difference(100.0, 101.0), 1 / 101)
    assert value_difference(math.nan, math.nan) == 0.0
    assert value_difference(math.nan, 54.0) is None
    assert value_difference(54, 54.0) == 0.0


def test_within_tolerance_accepts_rounding_and_refuses_behaviour():
    rounding = field_differences(
        {"path_length_m": 2063.764313220978, "slots": 45},
        {"path_length_m": 2063.7643117904663, "slots": 45},
    )
    assert list(rounding) == ["path_length_m"] and within_tolerance(rounding)
    moved = field_differences({"path_length_m": 2064.8}, {"path_length_m": 2063.8})
    assert not within_tolerance(moved)
    slot = field_differences({"slots": 46}, {"slots": 45})
    assert slot["slots"]["relative"] is None and not within_tolerance(slot)


def test_learned_methods_get_the_loose_tolerance():
    assert tolerance_of("dt-td3") == REL_TOL_LEARNED
    assert tolerance_of("planner-oracle") == tolerance_of("scripted") == REL_TOL


def test_compare_evaluation_names_the_scenario_and_field():
    saved = {
        "method": "dt-td3",
        "aggregate": {"completion_rate": 1.0},
        "scenarios": [{"scenario": 0, "slots": 45}, {"scenario": 1, "slots": 50}],
    }
    now = {
        "aggregate": {"completion_rate": 1.0},
        "scenarios": [{"scenario": 0, "slots": 45}, {"scenario": 1, "slots": 51}],
    }
    result = compare_evaluation(now, saved, full=True)
    assert not result["within_tolerance"] and result["aggregate_equal"]
    assert list(result["differences"]["scenarios"]) == ["1"]
    line = describe("m", result)
    assert "DIFFERENT" in line and "slots" in line and "scenarios 1" in line


def test_recheck_without_evaluations_exits_2(tmp_path):
    result = RUNNER.invoke(app, ["recheck", "--folder", str(tmp_path)])
    assert result.exit_code == 2 and "holds no evaluation" in result.stderr
    assert "Traceback" not in result.stderr


def test_recheck_exits_0_on_float_rounding_only_and_1_on_a_discrete_change(tmp_path):
    from skytwin.evaluate import evaluate

    saved = evaluate("dt-td3-ego-mix", indices=[0], workers=1, lower_bound=False)
    saved["scenarios"][0]["path_length_m"] *= 1 + 1e-5
    (tmp_path / "dt-td3-ego-mix.json").write_text(json.dumps(saved))
    result = RUNNER.invoke(app, ["recheck", "--folder", str(tmp_path), "--seeds", "0:1"])
    assert result.exit_code == 0, result.output
    assert "within tolerance" in result.stdout
    assert json.loads(result.stdout.splitlines()[-1])["dt-td3-ego-mix"]["within_tolerance"]
    saved["scenarios"][0]["slots"] += 1
    (tmp_path / "dt-td3-ego-mix.json").write_text(json.dumps(saved))
    result = RUNNER.invoke(app, ["recheck", "--folder", str(tmp_path), "--seeds", "0:1"])
    assert result.exit_code == 1 and "DIFFERENT" in result.stdout, result.output
