"""The race (issue 36, item 6): its training lines parse, its curves read the logs right."""

import numpy as np
import pytest
import typer

from skytwin.experiments import race
from skytwin.experiments.common import Budget, MissingDataError
from skytwin.experiments.figures import fig_race
from skytwin.jobs.cli import app
from skytwin.methods import get_method


@pytest.mark.parametrize("recipe", sorted(race.RECIPES))
def test_each_recipe_is_a_train_line_of_a_learned_method_at_the_race_minutes(recipe):
    argv = race.train_argv(recipe, "regulated-heavy", 3, "/tmp/nowhere")
    train = typer.main.get_command(app).commands["train"]
    params = train.make_context("train", argv[1:]).params  # parsed, not run
    assert get_method(params["method"]).learned
    assert (params["envs"], params["seed"]) == (race.RECIPES[recipe].envs, 3)
    assert params["max_minutes"] == race.MINUTES
    assert params["eval_every_minutes"] == race.EVAL_EVERY_MINUTES
    assert params["suite"] == "regulated-heavy" and params["threads"] == 1


def test_a_held_curve_is_the_last_validation_at_or_before_each_minute():
    rng = np.random.default_rng(4)
    minutes = np.sort(rng.uniform(0.5, 9.5, 12))
    values = rng.normal(size=12)
    grid = np.linspace(0, 10, 57)
    got = fig_race.held(minutes, values, grid)
    for g, v in zip(grid, got, strict=True):  # brute force
        before = np.flatnonzero(minutes <= g)
        assert (np.isnan(v) and before.size == 0) or v == values[before[-1]]


def _eval_csv(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = ("episode", "wall_s", *fig_race.KEYS)
    path.write_text(
        ",".join(keys) + "\n" + "".join(",".join(str(r[k]) for k in keys) + "\n" for r in rows)
    )


def test_the_figure_averages_the_runs_of_a_recipe_minute_by_minute(tmp_path):
    with pytest.raises(MissingDataError):
        fig_race.run(out=tmp_path / "out", budget=Budget(train_dir=tmp_path))
    folder = tmp_path / race.RACE / "regulated-heavy" / "td3-1"
    for seed, completed in ((0, (0.2, 0.6)), (1, (0.4, 1.0))):
        rows = [
            {"episode": 5 * (i + 1), "wall_s": 60.0 * (i + 1) + seed, "completion_rate": c,
             "return_mean": 10 * c, "mission_time_s_mean": 100 - c}
            for i, c in enumerate(completed)
        ]  # fmt: skip
        _eval_csv(folder / f"seed-{seed}_eval.csv", rows)
    result = fig_race.run(out=tmp_path / "out", budget=Budget(train_dir=tmp_path))
    curves = result["curves"]["regulated-heavy"]
    assert list(curves) == ["td3-1"] and curves["td3-1"]["runs"] == 2
    mean, low, high = curves["td3-1"]["completion_rate"]
    at = {m: i for i, m in enumerate(np.round(fig_race.GRID_MIN, 6))}
    assert np.isnan(mean[at[0.5]])  # before any validation
    assert mean[at[1.0]] == pytest.approx(0.2)  # seed 1 validates at 61 s: seed 0 alone
    assert (mean[at[2.5]], low[at[2.5]], high[at[2.5]]) == pytest.approx((0.8, 0.6, 1.0))
    assert (tmp_path / "out" / "fig_race.csv").is_file()
