"""The race: learners side by side at equal wall time (issue 36, item 6).

What: three recipes of one learning problem (the ``ego-link`` env: the ego state with
link entries, the ``progress`` reward, the clamped band, the twin shield), each trained
for the same minutes on one core of the same machine, two runs side by side, and
validated every minute on the same 10 validation cities:

- ``td3-1``: today's recipe: TD3 on one env, one update an env step, batch 256;
- ``td3-16``: TD3 on the batched env, 16 missions at once, batch 1 024, 0.25 updates an
  env step (``--envs 16``'s defaults, ``skytwin.learning.spec``);
- ``ppo-64``: PPO on the batched env, 64 missions at once, rollouts of 64 slots.

Why: a recipe's worth on a CPU is what it learns per minute, not per step; the steps
and updates a run takes are a result here, not a budget. Each run's best validated
policy (``policy.pt``, chosen on the validation cities, the same rule for every recipe)
flies the suite's 100 held-out cities.

Where (committed): ``models/race/<suite>/<recipe>/seed-<s>.{pt,json}`` (the policy and
its record), ``results/train/race/<suite>/<recipe>/seed-<s>{,_eval}.csv`` (the logs) and
``results/evaluation/<suite folder>/race/<recipe>.json`` (``evaluate_runs``: every run
on the held-out cities). :func:`train_argv` is the ``skytwin train`` line of one run;
:func:`ship` and :func:`evaluate` put a finished run in place; :func:`table_lines` and
``skytwin.experiments.figures.fig_race`` read what is committed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.paths import shipped

MINUTES = 10.0
"""Each run's wall time [min] (the issue's "within 10 minutes of training" target)."""
EVAL_EVERY_MINUTES = 1.0
"""Validation every this many minutes of wall time, in every recipe."""
SUITES = ("regulated-heavy", "paper")
"""The suites raced on (regulated-heavy first: the issue's)."""
RACE = "race"
"""The folder name of the race's files under models/, results/train/ and each suite's
evaluation folder."""


@dataclass(frozen=True)
class Recipe:
    """One way to train, by method and number of envs (every other option at its default)."""

    method: str
    envs: int
    what: str


RECIPES: dict[str, Recipe] = {
    "td3-1": Recipe("dt-td3-ego-link", 1, "TD3, one env, 1 update a step, batch 256 (today's)"),
    "td3-16": Recipe("dt-td3-ego-link", 16, "TD3, 16 envs, 0.25 updates a step, batch 1 024"),
    "ppo-64": Recipe("dt-ppo-ego-link", 64, "PPO, 64 envs, rollouts of 64 slots"),
}
"""The recipes raced, by name."""

CHECKPOINT_EVERY = 10**6
"""Episodes between checkpoints: none but the last (a replay buffer's checkpoint costs
seconds, and the recipes end different numbers of episodes a minute)."""


def train_argv(recipe: str, suite: str, seed: int, out: str | Path) -> list[str]:
    """The ``skytwin train`` arguments of one run of ``recipe`` (after ``skytwin``)."""
    r = RECIPES[recipe]
    return [
        "train", "--method", r.method, "--suite", suite, "--envs", str(r.envs),
        "--seed", str(seed), "--steps", str(10**9), "--max-minutes", f"{MINUTES:g}",
        "--eval-every-minutes", f"{EVAL_EVERY_MINUTES:g}",
        "--checkpoint-every", str(CHECKPOINT_EVERY), "--threads", "1", "--out", str(out),
    ]  # fmt: skip


def models_folder(suite: str, recipe: str) -> Path:
    """Where a recipe's shipped runs on ``suite`` are: ``models/race/<suite>/<recipe>``."""
    return shipped("models") / RACE / suite / recipe


def logs_folder(suite: str, recipe: str) -> Path:
    """Where a recipe's committed logs on ``suite`` are."""
    return shipped("results/train") / RACE / suite / recipe


def evaluation_path(suite: str, recipe: str) -> Path:
    """A recipe's evaluation over its runs on ``suite``'s held-out cities."""
    from skytwin.experiments.figures.fig_card import evaluation_folder

    return evaluation_folder(suite) / RACE / f"{recipe}.json"


def ship(run_dir: str | Path, suite: str, recipe: str, seed: int) -> dict[str, Any]:
    """Copy a finished run ``run_dir`` into its committed places (overwriting a rerun)."""
    from skytwin.learning.seed_runs import ship_seeds

    models, logs = models_folder(suite, recipe), logs_folder(suite, recipe)
    (record,) = ship_seeds(
        recipe, Path(run_dir).parent, range(seed, seed + 1), models.parent, logs.parent,
        overwrite=True, default=False,
    )  # fmt: skip
    return record


def evaluate(suite: str, recipe: str, workers: int = 1) -> dict[str, Any]:
    """Fly every shipped run of ``recipe`` on ``suite``'s 100 held-out cities; writes
    :func:`evaluation_path` and returns it."""
    from skytwin.evaluate import parse_seeds
    from skytwin.learning.seed_runs import evaluate_runs, run_policies
    from skytwin.methods import get_method
    from skytwin.outputs import prepare_file, write_text
    from skytwin.suites import suite_config

    path = prepare_file(evaluation_path(suite, recipe))  # before the flights, not after
    method = get_method(RECIPES[recipe].method)
    policies = run_policies(recipe, models_folder(suite, recipe).parent)
    cfg = suite_config(suite, {})
    result = evaluate_runs(method, cfg, parse_seeds("0:100"), policies, workers=workers)
    result["recipe"] = recipe
    write_text(path, json.dumps(result, indent=2) + "\n")
    return result


def records(suite: str, recipe: str) -> dict[int, dict[str, Any]]:
    """Seed -> the shipped record of each run of ``recipe`` on ``suite``."""
    folder = models_folder(suite, recipe)
    out = {}
    for path in sorted(folder.glob("seed-*.json")):
        out[int(path.stem.removeprefix("seed-"))] = json.loads(path.read_text(encoding="utf-8"))
    return dict(sorted(out.items()))


BASELINE = "scripted-ego-glide-safe"
"""The hand rule each recipe is compared with on the same cities (what learning must beat)."""


def _scenarios(path: Path) -> list[list[dict]] | None:
    """The scenario rows of each run of an evaluation file (None: no such file)."""
    if not path.is_file():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    if "runs" in data:
        return [run["scenarios"] for run in data["runs"].values()]
    return [data["scenarios"]]


def _span(values: list[float], fmt: str) -> str:
    low, high = min(values), max(values)
    return fmt.format(low) if low == high else f"{fmt.format(low)} .. {fmt.format(high)}"


def run_lines(suite: str) -> list[str]:
    """Markdown rows, one per recipe: its runs' steps, updates and minutes on ``suite``
    (from the records) and the held-out outcome over its runs ("not raced yet": none)."""
    out = ["| recipe | runs | env steps a run | updates a run | minutes a run "
           "| completed (runs) | crash-free (runs) | mission time [s] (completed) |",
           "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for recipe, r in RECIPES.items():
        recs, runs = records(suite, recipe), _scenarios(evaluation_path(suite, recipe))
        if not recs:
            out.append(f"| `{recipe}` ({r.what}) | 0 | not raced yet | | | | | |")
            continue
        steps = _span([x["steps"] for x in recs.values()], "{:,}").replace(",", " ")
        updates = _span([x["updates"] for x in recs.values()], "{:,}").replace(",", " ")
        minutes = _span([x["wall_time_s"] / 60 for x in recs.values()], "{:.1f}")
        cells = ["-", "-", "-"]
        if runs:
            done = [np.mean([s["completed"] for s in run]) for run in runs]
            safe = [np.mean([s["crashes"] == 0 for s in run]) for run in runs]
            times = [s["mission_time_s"] for run in runs for s in run if s["completed"]]
            cells = [_span(done, "{:.0%}"), _span(safe, "{:.0%}"),
                     f"{np.mean(times):.1f}" if times else "-"]  # fmt: skip
        out.append(f"| `{recipe}` ({r.what}) | {len(recs)} | {steps} | {updates} | {minutes} | "
                   + " | ".join(cells) + " |")  # fmt: skip
    return out


def stats_lines(suite: str) -> list[str]:
    """Over runs (``skytwin.experiments.tables.hard.run_table``): each recipe's score on
    the held-out cities (the reference's time over the recipe's, 0 failed), and P(A > B)
    of each recipe against :data:`BASELINE` and of the batched recipes against today's."""
    from skytwin.experiments.figures.fig_card import ORACLE, evaluation_folder
    from skytwin.experiments.tables.hard import run_table

    folder = evaluation_folder(suite)
    runs = {name: found for name in (ORACLE, BASELINE)
            if (found := _scenarios(folder / f"{name}.json"))}  # fmt: skip
    runs |= {r: found for r in RECIPES if (found := _scenarios(evaluation_path(suite, r)))}
    pairs = tuple((r, BASELINE) for r in RECIPES) + (("td3-16", "td3-1"), ("ppo-64", "td3-1"))
    return run_table(runs, pairs) if len(runs) > 2 else []


def table(suite: str) -> str:
    """The race's tables on ``suite`` (the runs, then the statistics over runs)."""
    stats = stats_lines(suite)
    return "\n".join(run_lines(suite) + ([""] + stats if stats else []))
