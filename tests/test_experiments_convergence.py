"""Convergence figures from tiny training logs written here (tmp_path)."""

import numpy as np
import pytest

from skytwin.experiments.common import LEARNED_METHODS, Budget, number, read_csv, write_csv
from skytwin.experiments.figures import fig_convergence, fig_served_collisions
from skytwin.experiments.registry import canonical, make_figure


def _logs(tmp_path, episodes=45, methods=LEARNED_METHODS):
    rng = np.random.default_rng(0)
    for j, method in enumerate(methods):
        rows = []
        for e in range(episodes):
            crashes = int(rng.integers(0, 3)) if e < 20 else 0
            rows.append(
                {
                    "episode": e + 1,
                    "episode_return": 10.0 * e / (j + 1) + rng.normal(),
                    "slots": 500,
                    "gus_served": min(10, e // (j + 1)),
                    "averted_collisions": int(rng.integers(0, 5)),
                    "crashes": crashes,
                    "completed": e > 30,
                }
            )
        write_csv(rows, tmp_path / f"{method}.csv")
    return Budget(train_dir=tmp_path)


def test_convergence_writes_png_and_csv_with_the_paper_smoothing(tmp_path):
    budget = _logs(tmp_path / "train")
    out = tmp_path / "fig"
    made = make_figure("fig_convergence", out=out, budget=budget)
    assert made["png"].stat().st_size > 10_000
    rows = [r for r in read_csv(out / "fig_convergence.csv") if r["method"] == "td3"]
    assert len(rows) == 45
    raw = np.array([number(r["episode_return"]) for r in rows])
    # smoothed value = trailing mean over 20 episodes; band = half the std of that window
    assert number(rows[30]["episode_return_smooth"]) == pytest.approx(raw[11:31].mean(), rel=1e-5)
    assert number(rows[30]["episode_return_halfstd"]) == pytest.approx(
        raw[11:31].std() / 2, rel=1e-4
    )
    summary = {r["method"]: r for r in read_csv(out / "fig_convergence_summary.csv")}
    # the steepest learner (dt-td3 here) reaches the common threshold first
    first = {m: number(summary[m]["episodes_to_threshold"]) for m in summary}
    assert first["dt-td3"] == min(v for v in first.values() if v == v)


def test_served_collisions_adds_averted_and_crashes(tmp_path):
    budget = _logs(tmp_path / "train", episodes=25)
    out = tmp_path / "fig"
    made = make_figure("served_collisions", out=out, budget=budget)
    assert made["png"].exists()
    for r in read_csv(out / "fig_served_collisions.csv"):
        assert number(r["collisions"]) == number(r["averted_collisions"]) + number(r["crashes"])


def test_missing_logs_and_unknown_figures_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no training log"):
        fig_convergence.run(out=tmp_path, budget=Budget(train_dir=tmp_path))
    with pytest.raises(FileNotFoundError, match="no training log"):
        fig_served_collisions.run(out=tmp_path, budget=Budget(train_dir=tmp_path))
    with pytest.raises(KeyError, match="known: sa_convergence"):
        canonical("fig_nonsense")
    assert canonical("fig_served-collisions") == "served_collisions"


def test_cli_figure_and_reproduce_from_given_logs(tmp_path):
    from typer.testing import CliRunner

    from skytwin.jobs.cli import app

    _logs(tmp_path / "train", episodes=30)
    runner = CliRunner()
    args = ["--logs", str(tmp_path / "train"), "--out", str(tmp_path / "fig")]
    res = runner.invoke(app, ["figure", "fig_convergence", *args])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "fig" / "fig_convergence.png").exists()
    res = runner.invoke(app, ["reproduce", "--only", "convergence,served_collisions", *args])
    assert res.exit_code == 0, res.output
    log = read_csv(tmp_path / "fig" / "reproduce_log.csv")
    assert [r["figure"] for r in log] == ["convergence", "served_collisions"]
    assert number(log[-1]["total_s"]) >= number(log[0]["seconds"])


def test_reproduce_skips_a_figure_whose_repository_data_is_absent(tmp_path):
    """As from a wheel install: no committed evaluations; the other figures are drawn.

    The ``endurance`` suite has no committed evaluation (no monkeypatching of a folder
    function, which a module imported meanwhile would keep).
    """
    from typer.testing import CliRunner

    from skytwin.experiments.figures.fig_card import evaluation_folder
    from skytwin.jobs.cli import app

    assert not evaluation_folder("endurance").exists()
    _logs(tmp_path / "train", episodes=30)
    args = ["--logs", str(tmp_path / "train"), "--out", str(tmp_path / "fig")]
    args += ["--suite", "endurance"]
    res = CliRunner().invoke(app, ["reproduce", "--only", "card,convergence", *args])
    assert res.exit_code == 0, res.output
    assert "card: skipped, no planner-oracle evaluation" in res.output
    assert "skipped for lack of repository data: card" in res.output
    assert "1 figures in" in res.output and str((tmp_path / "fig").resolve()) in res.output
    assert (tmp_path / "fig" / "fig_convergence.png").exists()
    assert not (tmp_path / "fig" / "fig_card.png").exists()
    res = CliRunner().invoke(app, ["reproduce", "--only", "card", *args])
    assert res.exit_code == 2 and "no figure could be drawn" in res.output


def test_figure_and_reproduce_default_to_an_ignored_folder():
    """Their default output lands on no tracked file: git ignores the whole folder."""
    import subprocess

    from skytwin.experiments.common import FIGURES_DIR, OUTPUT_DIR

    assert OUTPUT_DIR != FIGURES_DIR
    probe = OUTPUT_DIR / "fig_card.png"
    ignored = subprocess.run(["git", "check-ignore", "-q", str(probe)], cwd=OUTPUT_DIR.parent)
    assert ignored.returncode == 0, f"{probe} is not ignored by git"


def test_cli_bad_input_exits_2_with_a_message(tmp_path):
    from typer.testing import CliRunner

    from skytwin.jobs.cli import app

    runner = CliRunner()
    res = runner.invoke(app, ["figure", "nonsense"])
    assert res.exit_code == 2 and "unknown figure" in res.output
    res = runner.invoke(
        app, ["figure", "convergence", "--logs", str(tmp_path), "--out", str(tmp_path)]
    )
    assert res.exit_code == 2 and "no training log" in res.output
    res = runner.invoke(app, ["reproduce", "--backend", "spark", "--only", "convergence"])
    assert res.exit_code == 2 and "backend" in res.output
    res = runner.invoke(app, ["figure", "trajectory", "--showcase", "dt-td4"])
    assert res.exit_code == 2 and "dt-td4" in res.output and "Traceback" not in res.output


def test_retrain_writes_policies_and_logs_the_figures_then_use(tmp_path):
    from pathlib import Path

    from skytwin.experiments.retrain import retrain_all

    budget = retrain_all(Budget(workers=1), steps=100, echo=lambda _: None, runs_dir=tmp_path)
    assert set(budget.policies) == set(LEARNED_METHODS)
    assert all(Path(p).exists() for p in budget.policies.values())
    made = make_figure("convergence", out=tmp_path / "fig", budget=budget)
    rows = read_csv(tmp_path / "fig" / "fig_convergence.csv")
    assert made["png"].exists() and {r["method"] for r in rows} == set(LEARNED_METHODS)


def test_retrain_reads_the_run_record_of_the_shipped_model(tmp_path, monkeypatch):
    import json

    from skytwin.experiments import retrain

    monkeypatch.setattr(retrain, "MODELS_DIR", tmp_path)
    run = {"steps": 7, "train_freq": 3, "max_minutes": 1.5, "not_a_field": 1}
    (tmp_path / "td3.json").write_text(json.dumps({"policy_meta": {"run": run}}))
    spec = retrain.shipped_spec("td3")
    assert (spec.steps, spec.train_freq, spec.max_minutes) == (7, 3, 1.5)
    assert retrain.shipped_spec("td3", steps=11).steps == 11
    finished = {"run": {"run": {**run, "steps": 9}}, "policy_meta": {"run": run}}
    (tmp_path / "td3.json").write_text(json.dumps(finished))
    assert retrain.shipped_spec("td3").steps == 9


def test_convergence_summarises_each_group_against_its_own_threshold(tmp_path):
    """Paper methods and ego-safe variants: one panel each, thresholds per group."""
    from skytwin.experiments.common import EGO_METHODS

    budget = _logs(tmp_path / "train", methods=("dt-td3", "td3"))
    _logs(tmp_path / "train", episodes=60, methods=EGO_METHODS[:2])
    results = fig_convergence.run(out=tmp_path / "fig", budget=budget)
    assert set(results["groups"]) == {"paper", "ego-safe"}
    by_group = {}
    for row in results["summary"]:
        by_group.setdefault(row["group"], set()).add(row["threshold"])
    assert all(len(t) == 1 for t in by_group.values())  # one threshold per group
    assert by_group["paper"] != by_group["ego-safe"]
    assert fig_convergence.plot(results, tmp_path / "fig").stat().st_size > 10_000


def test_trial_curves_are_the_mean_over_runs_with_the_pooled_window_std(tmp_path):
    """fig_trial: per episode the mean of the runs' trailing means; band from every value."""
    from skytwin.experiments.figures import fig_trial

    rng = np.random.default_rng(1)
    runs = [rng.normal(k, 1.0 + k, size=30 + 5 * k) for k in range(3)]
    mean, std = fig_trial.over_runs(runs, window=20)
    assert mean.size == 30  # the shortest run
    for i in (0, 7, 19, 29):
        lo = max(0, i - 19)
        pooled = np.concatenate([r[lo : i + 1] for r in runs])
        assert mean[i] == pytest.approx(np.mean([r[lo : i + 1].mean() for r in runs]))
        assert std[i] == pytest.approx(pooled.std(), rel=1e-9)  # equal windows: pooled std


def test_trial_figure_reads_the_seed_runs_and_refuses_without_any(tmp_path):
    from skytwin.experiments.common import MissingDataError

    train = tmp_path / "train"
    for seed in range(2):
        _logs(train / "dt-td3", episodes=25 + seed, methods=[f"seed-{seed}"])
    _logs(train / "td3", episodes=24, methods=["seed-0"])
    made = make_figure("trial", out=tmp_path / "fig", budget=Budget(train_dir=train))
    assert made["png"].exists()
    rows = read_csv(tmp_path / "fig" / "fig_trial.csv")
    runs = {r["method"]: int(number(r["runs"])) for r in rows}
    assert runs == {"dt-td3": 2, "td3": 1}
    assert sum(r["method"] == "dt-td3" for r in rows) == 25  # the shorter of its two runs
    with pytest.raises(MissingDataError, match="no training runs"):
        make_figure("trial", out=tmp_path / "fig", budget=Budget(train_dir=tmp_path / "none"))


def test_figure_data_that_do_not_fit_together_is_one_line_and_exit_2(monkeypatch):
    from typer.testing import CliRunner

    from skytwin.experiments import registry
    from skytwin.jobs.cli import app

    def mismatched(*args, **kwargs):
        raise ValueError("dt-td3 run 0: its scenarios are not the oracle's (missing [3])")

    monkeypatch.setattr(registry, "make_figure", mismatched)
    res = CliRunner().invoke(app, ["figure", "runs"])
    assert res.exit_code == 2 and "not the oracle's" in res.output
    assert "Traceback" not in res.output
