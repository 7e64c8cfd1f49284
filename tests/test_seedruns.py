"""Seeds as an axis: one run per seed (locally and on Ray), shipping, evaluation over runs,
and the statistics over runs."""

import csv
import itertools
import json

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.experiments.statistics.runstats import (
    city_scores,
    improvement_probability,
    iqm,
    iqm_interval,
    performance_profile,
    score_matrix,
)
from skytwin.learning.seed_runs import (
    evaluate_runs,
    first_step_at,
    merge_runs,
    parse_runs,
    run_policies,
    ship_seeds,
    train_seeds,
)
from skytwin.learning.spec import RunSpec
from skytwin.methods import get_method

CFG = Config().override({"slot.max_slots": 20})
SPEC = RunSpec(steps=60, preset="mlp", learning_starts=30, buffer_size=500, batch_size=16,
               eval_every=2, checkpoint_every=1)  # fmt: skip


def _untimed(path):
    with path.open() as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def local_ray():
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_two_seeds_give_the_same_records_locally_and_on_ray(tmp_path, local_ray):
    m = get_method("dt-td3-ego-link")
    here = train_seeds(m, SPEC, range(2), tmp_path / "local", CFG, workers=1)
    there = train_seeds(m, SPEC, range(2), tmp_path / "ray", CFG, backend="ray", workers=2)
    for s in ("0", "1"):
        a, b = here["runs"][s], there["runs"][s]
        assert {k: a[k] for k in ("steps", "episodes", "updates", "best_validation")} == {
            k: b[k] for k in ("steps", "episodes", "updates", "best_validation")
        }
        rows = [_untimed(tmp_path / d / f"seed-{s}" / "train.csv") for d in ("local", "ray")]
        assert rows[0] == rows[1] and len(rows[0]) >= 3
    seed0, seed1 = (_untimed(tmp_path / "local" / f"seed-{s}" / "train.csv") for s in (0, 1))
    assert seed0 != seed1  # the seed is an axis: the runs differ
    assert json.loads((tmp_path / "local" / "summary.json").read_text()) == here
    models = tmp_path / "models"
    ship_seeds("dt-td3-ego-link", tmp_path / "local", range(2), models, tmp_path / "logs")
    assert set(run_policies("dt-td3-ego-link", models)) == {0, 1}
    assert (models / "dt-td3-ego-link.pt").read_bytes() == (
        models / "dt-td3-ego-link" / "seed-0.pt"
    ).read_bytes()  # the default policy is the lowest seed's, not the best
    beside = tmp_path / "beside"  # a study of runs beside a longer shipped default
    (beside / "dt-td3-ego-link.pt").parent.mkdir()
    (beside / "dt-td3-ego-link.pt").write_bytes(b"the long run")
    ship_seeds("dt-td3-ego-link", tmp_path / "local", range(2), beside, tmp_path / "l2",
               default=False)  # fmt: skip
    assert set(run_policies("dt-td3-ego-link", beside)) == {0, 1}
    assert (beside / "dt-td3-ego-link.pt").read_bytes() == b"the long run"
    assert not (beside / "dt-td3-ego-link.json").exists()
    record = json.loads((models / "dt-td3-ego-link" / "seed-1.json").read_text())
    assert record["seed_run"]["steps"] == 60 and "wall_time_s" in record["seed_run"]
    # runs evaluated apart and merged are the runs evaluated together
    policies = run_policies("dt-td3-ego-link", models)
    both = evaluate_runs(m, CFG, range(2), policies, workers=1)
    parts = [evaluate_runs(m, CFG, range(2), {s: policies[s]}, workers=1) for s in (0, 1)]
    assert merge_runs(*parts) == both
    with pytest.raises(ValueError, match="differ"):
        merge_runs(parts[0], evaluate_runs(m, CFG, range(1), {1: policies[1]}, workers=1))


def test_first_step_at_reads_the_validation_log(tmp_path):
    (tmp_path / "train.csv").write_text("episode,step\n1,100\n2,250\n3,400\n")
    (tmp_path / "eval.csv").write_text("episode,completion_rate\n1,0.5\n2,0.95\n3,1.0\n")
    assert first_step_at(tmp_path / "eval.csv") == 250
    assert first_step_at(tmp_path / "eval.csv", 1.01) is None


def test_parse_runs():
    have = {0: "a", 1: "b", 3: "c"}
    assert parse_runs("all", have) == have and parse_runs("0,3", have) == {0: "a", 3: "c"}
    with pytest.raises(ValueError, match="not shipped"):
        parse_runs("2", have)
    with pytest.raises(ValueError, match="no shipped run"):
        parse_runs("all", {})


def test_city_scores_are_oracle_over_method_and_zero_on_failure():
    s = city_scores([100.0, None, 50.0], [80.0, 80.0, None])
    assert s[0] == pytest.approx(0.8) and s[1] == 0.0 and np.isnan(s[2])


def test_scene_file_flights_pair_with_the_oracle_by_their_gu_draw():
    def row(gu, t):
        return {"scenario": "helsinki", "gu_seed": gu, "completed": t is not None,
                "mission_time_s": t}  # fmt: skip

    oracle = [row(0, 50.0), row(1, 80.0), row(2, 60.0)]
    run = [row(2, 120.0), row(0, 100.0), row(1, None)]  # another order, one failed
    assert score_matrix([run], oracle).tolist() == [[0.5, 0.0, 0.5]]
    with pytest.raises(ValueError, match="not the oracle's"):
        score_matrix([run[:2]], oracle)


def test_iqm_is_the_mean_of_the_middle_half():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0])
    assert iqm(x) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))


TRUTH = 0.8


def _symmetric_runs(rng, runs, cities=20):
    """(runs, cities) scores: city values evenly over 0.6 .. 1.0, a run effect N(0, 0.05)
    shared by all the cities of a run (one policy flies them all), noise N(0, 0.02). The
    law of a score is symmetric about 0.8, so its interquartile mean is TRUTH exactly."""
    city = np.linspace(TRUTH - 0.2, TRUTH + 0.2, cities)
    return city + rng.normal(0, 0.05, (runs, 1)) + rng.normal(0, 0.02, (runs, cities))


def _coverage(bootstrap, draws=300, runs=10):
    rng = np.random.default_rng(0)
    hits = 0
    for k in range(draws):
        r = iqm_interval(_symmetric_runs(rng, runs), np.random.default_rng(k), bootstrap)
        hits += r["low"] <= TRUTH <= r["high"]
    return hits / draws


def test_iqm_interval_covers_the_truth_and_shrinks_with_runs():
    rng = np.random.default_rng(0)
    widths = {3: [], 12: []}
    for _ in range(20):
        for runs in widths:
            r = iqm_interval(_symmetric_runs(rng, runs), rng)
            assert r["low"] <= r["iqm"] <= r["high"] and r["runs"] == runs
            widths[runs].append(r["high"] - r["low"])
    assert np.mean(widths[12]) < 0.7 * np.mean(widths[3])  # ~ 1 / sqrt(runs)
    # Over 300 experiments the whole-runs interval holds the truth near its 95 %: a
    # percentile bootstrap of 10 runs is about mean +- 1.96 * sqrt(9 / 10) * s / sqrt(10),
    # which a t law with 9 degrees of freedom holds 90.4 % of the time (measured 0.893);
    # [0.84, 0.97] is 3 standard errors (0.017) of 300 draws either side of 0.904.
    assert 0.84 <= _coverage("runs") <= 0.97
    # Resampling each city's runs apart treats the shared run effect as independent noise:
    # its interval is too narrow for this truth (measured 0.42)
    assert _coverage("stratified") < 0.6


def _exact_bootstrap_range(resamples):
    """Lowest and highest IQM over every equally likely resample (each a list of scores)."""
    values = [iqm(np.array(x)) for x in resamples]
    return min(values), max(values)


def test_iqm_interval_bootstraps_match_the_enumerated_resamples():
    # 2 runs x 2 cities: 4 whole-run resamples, 4 x 4 stratified ones, each of mass at
    # least 1/16 > 2.5 %: the 2.5 and 97.5 percentiles are the lowest and highest value
    m = np.array([[0.2, 0.9], [0.6, 0.4]])
    pick = list(itertools.product(range(2), repeat=2))  # the runs drawn, with replacement
    whole = [m[list(i)].ravel() for i in pick]
    strata = [[m[i, 0] for i in c0] + [m[i, 1] for i in c1] for c0 in pick for c1 in pick]
    for bootstrap, resamples in (("runs", whole), ("stratified", strata)):
        r = iqm_interval(m, np.random.default_rng(3), bootstrap)
        assert (r["low"], r["high"]) == pytest.approx(_exact_bootstrap_range(resamples))
    assert _exact_bootstrap_range(whole) == pytest.approx((0.5, 0.55))
    assert _exact_bootstrap_range(strata) == pytest.approx((0.3, 0.75))
    with pytest.raises(ValueError, match="stratified"):
        iqm_interval(m, np.random.default_rng(3), "cities")


def _pairs_counted(a, b):
    """P(A > B), ties half, by counting every (run of A, run of B) pair city by city."""
    per_city = []
    for c in range(a.shape[1]):
        wins = [1.0 if x > y else 0.5 if x == y else 0.0 for x in a[:, c] for y in b[:, c]]
        per_city.append(sum(wins) / len(wins))
    return sum(per_city) / len(per_city)


def test_probability_of_improvement_statistics():
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(2)
    a = rng.uniform(0.7, 0.9, (5, 40))
    same = improvement_probability(a, a, rng)
    assert same["p"] == pytest.approx(0.5) and same["low"] <= 0.5 <= same["high"]
    better = improvement_probability(a + 0.5, a, rng)
    assert better["p"] == 1.0 and better["low"] == 1.0
    # unequal runs and ties (rounded scores): brute-force pair counting, and rliable's
    # definition (the Mann-Whitney U of A over B / (runs A x runs B), averaged over cities)
    x, y = np.round(rng.uniform(0.6, 1.0, (5, 30)), 1), np.round(rng.uniform(0.5, 1.0, (3, 30)), 1)
    got = improvement_probability(x, y, rng)
    rliable = np.mean([mannwhitneyu(x[:, c], y[:, c]).statistic / 15 for c in range(30)])
    assert got["p"] == pytest.approx(_pairs_counted(x, y)) == pytest.approx(rliable)
    assert 0.5 < got["p"] < 1.0 and got["low"] <= got["p"] <= got["high"]


def test_probability_of_improvement_bootstraps_match_the_enumerated_resamples():
    # A's two runs each win one city against B's one run: whole runs always keep one win
    # each (P = 0.5); each city's runs drawn apart can give A two losses or two wins, each
    # with mass 1/16 > 2.5 %
    a, b = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([[0.5, 0.5]])
    pick = list(itertools.product(range(2), repeat=2))
    whole = [_pairs_counted(a[list(i)], b) for i in pick]
    strata = [
        _pairs_counted(np.column_stack([a[list(c0), 0], a[list(c1), 1]]), b)
        for c0 in pick
        for c1 in pick
    ]
    for bootstrap, values in (("runs", whole), ("stratified", strata)):
        r = improvement_probability(a, b, np.random.default_rng(4), bootstrap)
        assert r["p"] == 0.5 and (r["low"], r["high"]) == (min(values), max(values))
    assert (min(whole), max(whole)) == (0.5, 0.5) and (min(strata), max(strata)) == (0.0, 1.0)


def test_performance_profile_is_a_decreasing_share():
    m = np.array([[0.2, 0.5, 0.9], [0.4, 0.6, np.nan]])
    prof = performance_profile(m, np.array([0.0, 0.45, 0.95]))
    assert prof.tolist() == [1.0, 0.6, 0.0]


def _dies_once(task):
    """Kill this worker process the first time each task runs; then square the number."""
    import os
    from pathlib import Path

    n, marks = task
    mark = Path(marks) / f"{n}.started"
    if not mark.exists():
        mark.write_text(str(os.getpid()))
        os._exit(1)  # the worker is killed mid-task
    return n * n


def test_a_ray_worker_killed_mid_sweep_is_retried_with_the_same_result(tmp_path, local_ray):
    import sys

    from skytwin.tasks import run_tasks

    local_ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    tasks = [(n, str(tmp_path)) for n in range(2)]
    assert run_tasks(_dies_once, tasks, backend="ray", workers=2) == [0, 1]
    assert len(list(tmp_path.glob("*.started"))) == 2  # every task's first worker died


def test_the_summary_over_runs_prints_when_a_run_completed_none(capsys):
    from skytwin.jobs.cli_missions import _print_eval
    from skytwin.learning.seed_runs import runs_result

    agg = {"missions": 2, "completion_rate": 0.5, "crash_free_rate": 1.0, "served_mean": 5.0,
           "averted_mean": 0.0, "crashes_total": 0, "path_length_m_mean": 900.0}  # fmt: skip
    runs = {
        "0": {"aggregate": agg | {"mission_time_s_mean": 60.0}},
        "1": {"aggregate": agg | {"completion_rate": 0.0, "mission_time_s_mean": None}},
    }
    result = runs_result("dt-td3-ego-link", {}, runs)
    assert "mission_time_s_mean" not in result["aggregate"]  # no mean over a run without one
    _print_eval(result)
    out = capsys.readouterr().out
    assert "completion 25%" in out and "mission time -" in out
