"""experiments.common / backends: statistics against closed forms, backends agree."""

import math

import numpy as np
import pytest

from skytwin.experiments.common import (
    Budget,
    grid_points,
    mean_ci,
    number,
    read_csv,
    rolling,
    summarize,
    write_csv,
)
from skytwin.experiments.statistics.logs import episodes_to_reach, load_training_logs
from skytwin.tasks import run_tasks


def _square(x):
    return x * x


def test_mean_ci_matches_the_t_interval_closed_form():
    # n = 4, mean 2.5, s = sqrt(5/3); t_{0.975, 3} = 3.182446305...
    mean, half, n = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert (mean, n) == (2.5, 4)
    assert half == pytest.approx(3.182446305284263 * math.sqrt(5 / 3) / 2, rel=1e-9)


def test_mean_ci_ignores_missing_values_and_has_no_interval_for_one_value():
    assert mean_ci([None, float("nan"), 7.0]) == (7.0, pytest.approx(math.nan, nan_ok=True), 1)
    mean, half, n = mean_ci([])
    assert n == 0 and math.isnan(mean) and math.isnan(half)


def test_ci_covers_the_true_mean_about_95_percent_of_the_time():
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(400):
        mean, half, _ = mean_ci(rng.normal(3.0, 2.0, size=10))
        hits += abs(mean - 3.0) <= half
    assert 0.92 <= hits / 400 <= 0.98


def test_rolling_equals_brute_force_trailing_window():
    x = np.random.default_rng(1).normal(size=57)
    mean, std = rolling(x, 20)
    for i in range(x.size):
        w = x[max(0, i - 19) : i + 1]
        assert mean[i] == pytest.approx(w.mean())
        assert std[i] == pytest.approx(w.std(), abs=1e-9)
    with pytest.raises(ValueError, match="window"):
        rolling(x, 0)


def test_episodes_to_reach_is_the_first_crossing():
    x = np.r_[np.zeros(30), np.ones(30)]
    # the trailing mean of 20 reaches 0.5 after 10 ones: episode 40
    assert episodes_to_reach(x, 0.5, 20) == 40
    assert episodes_to_reach(x, 2.0, 20) is None


def test_grid_points_keeps_both_ends():
    values = (5, 10, 15, 20, 25)
    assert grid_points(values, None) == list(values)
    assert grid_points(values, 3) == [5, 15, 25]
    assert grid_points(values, 2) == [5, 25]
    assert grid_points(values, 9) == list(values)
    # the paper's default scenario replaces the nearest interior pick (an end at 2 points)
    assert grid_points(values, 3, anchor=10) == [5, 10, 25]
    assert grid_points((5, 10, 15, 20), 3, anchor=10) == [5, 10, 20]
    assert grid_points(values, 2, anchor=10) == [10, 25]
    assert grid_points(values, 4, anchor=10) == [5, 10, 20, 25]
    # one point: the default scenario itself (REPORT promises it is always flown)
    assert grid_points(values, 1, anchor=10) == [10]
    assert grid_points(values, 1) == [15]


def test_budget_rejects_bad_values():
    with pytest.raises(ValueError, match="backend"):
        Budget(backend="spark")
    with pytest.raises(ValueError, match="scenarios"):
        Budget(scenarios=0)


def test_local_backend_pool_equals_serial_and_keeps_order():
    tasks = list(range(7))
    assert run_tasks(_square, tasks, "local", workers=2) == [t * t for t in tasks]
    assert run_tasks(_square, tasks, "local", workers=1) == [t * t for t in tasks]
    with pytest.raises(ValueError, match="backend"):
        run_tasks(_square, tasks, "dask")


def _slow_square(x):
    import time

    time.sleep(0.3)
    return x * x


@pytest.mark.parametrize("workers", [1, 2])
def test_run_tasks_passes_on_each_result_and_keeps_those_done_on_ctrl_c(workers):
    seen = {}
    tasks = list(range(6))
    assert run_tasks(_square, tasks, workers=workers, on_result=seen.__setitem__) == [
        t * t for t in tasks
    ]
    assert seen == {t: t * t for t in tasks}
    kept = {}

    def ctrl_c_at_the_second(i, value):
        kept[i] = value
        if len(kept) == 2:
            raise KeyboardInterrupt

    tasks = list(range(24))  # 0.3 s each: 3.6 s on two workers, far longer than a reaction
    with pytest.raises(KeyboardInterrupt):
        run_tasks(_slow_square, tasks, workers=workers, on_result=ctrl_c_at_the_second,
                  workers_interruptible=False)  # fmt: skip
    # what was running still finishes and is passed on; what had not started is cancelled
    assert 2 <= len(kept) < len(tasks) and all(v == i * i for i, v in kept.items())
    assert len(kept) == 2 or workers > 1  # in this process nothing runs after the Ctrl-C


def test_summarize_counts_failures_and_caps_failed_missions_at_the_limit():
    rows = [
        {"completed": True, "mission_time_s": 100.0, "crashes": 0},
        {"completed": True, "mission_time_s": 200.0, "crashes": 0},
        {"completed": False, "mission_time_s": None, "crashes": 2},
    ]
    for r in rows:
        r.update(
            gus_served=10, averted_collisions=1, path_length_m=5.0, slots=3, episode_return=1.0
        )
    row = summarize("users", 10, "dt-td3", rows, limit_s=600.0)
    assert (row["missions"], row["completed"], row["failed"], row["crashed_missions"]) == (
        3,
        2,
        1,
        1,
    )
    assert row["mission_time_s_mean"] == pytest.approx(150.0)
    assert row["mission_time_capped_s_mean"] == pytest.approx(300.0)
    assert row["completion_rate"] == pytest.approx(2 / 3)


def test_csv_round_trip_and_training_log_columns(tmp_path):
    path = write_csv(
        [{"return": 1.5, "crashes": 0}, {"return": float("nan"), "crashes": 3}],
        tmp_path / "td3.csv",
    )
    rows = read_csv(path)
    assert [number(r["return"]) for r in rows][0] == 1.5 and math.isnan(number(rows[1]["return"]))
    logs = load_training_logs(tmp_path, ["td3", "ddpg"])
    assert list(logs) == ["td3"]
    assert logs["td3"]["episode"].tolist() == [1.0, 2.0]
    assert logs["td3"]["episode_return"][0] == 1.5


def test_evaluation_table_ratios_are_per_scenario_means(tmp_path):
    """x oracle / x bound average the per-scenario ratios over completed missions only."""
    import json

    from skytwin.experiments.tables.report import evaluation_table

    def run(times, bounds=None):
        rows = []
        for i, t in enumerate(times):
            row = {"scenario": i, "completed": t is not None, "mission_time_s": t}
            if bounds:
                row["lower_bound_s"] = bounds[i]
            rows.append(row)
        agg = {
            "completion_rate": 0.5, "crash_free_rate": 1.0, "mission_time_s_mean": 1.0,
            "served_mean": 1.0, "averted_mean": 0.0, "crashes_total": 0,
            "path_length_m_mean": 1.0,
        }  # fmt: skip
        return {"aggregate": agg, "scenarios": rows}

    (tmp_path / "planner-oracle.json").write_text(json.dumps(run([50.0, 40.0], [25.0, 20.0])))
    (tmp_path / "dt-td3.json").write_text(json.dumps(run([100.0, None])))
    table = evaluation_table(tmp_path, tmp_path / "no-models")
    row = next(line for line in table.splitlines() if "`dt-td3`" in line)
    cells = [c.strip() for c in row.split("|")]
    assert cells[5:7] == ["2.00", "4.00"]  # 100 / 50 and 100 / 25, scenario 1 failed
    oracle = next(line for line in table.splitlines() if "`planner-oracle`" in line)
    assert [c.strip() for c in oracle.split("|")][5:7] == ["1.00", "2.00"]


def test_claims_count_wins_on_capped_and_completed_only_means():
    from skytwin.experiments.tables.report import claims

    def row(x, method, capped, done, completed):
        return {
            "data_mbit": str(x),
            "method": method,
            "mission_time_capped_s_mean": str(capped),
            "mission_time_capped_s_ci95": "1",
            "mission_time_s_mean": str(done),
            "mission_time_s_ci95": "1",
            "completed": str(completed),
        }

    rows = [
        row(5, "dt-td3", 70, 60, 49),  # one failure: slower capped, faster when done
        row(5, "td3", 62, 62, 50),
        row(10, "dt-td3", 60, 60, 50),
        row(10, "td3", 80, 70, 48),
    ]
    first = claims(rows, "data_mbit")[0]
    assert first.startswith("dt-td3 faster than td3: 1/2 points (1 with CIs apart)")
    assert "completed missions only: 2/2 points (1 with CIs apart)" in first
    assert first.endswith("completes more at 1, fewer at 1")


def test_paired_compares_the_same_scenarios_only():
    from skytwin.experiments.tables.report import paired

    def rows(times):  # None: not completed
        return [
            {"scenario": i, "completed": t is not None, "mission_time_s": t}
            for i, t in enumerate(times)
        ]

    a = rows([60.0, 70.0, None, 50.0, 80.0])
    b = rows([62.0, 70.0, 55.0, None, 90.0])
    r = paired(a, b)
    assert (r["both"], r["a_only"], r["b_only"]) == (3, 1, 1)
    assert (r["a_faster"], r["b_faster"]) == (2, 0)  # scenario 1 is a tie
    assert r["diff_s_mean"] == pytest.approx(-4.0)  # (-2 + 0 - 10) / 3
    from scipy import stats

    half = stats.t.ppf(0.975, 2) * np.std([-2.0, 0.0, -10.0], ddof=1) / np.sqrt(3)
    assert r["diff_s_ci95"] == pytest.approx(half)


def test_every_method_the_figures_name_is_in_the_registry():
    from skytwin.experiments.common import EXTRA_METHODS, SWEEP_METHODS, TRAINED_GROUPS
    from skytwin.methods import METHODS

    named = {*EXTRA_METHODS, *SWEEP_METHODS, *(m for g in TRAINED_GROUPS.values() for m in g)}
    assert named <= set(METHODS), named - set(METHODS)
