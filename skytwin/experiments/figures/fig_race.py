"""The race's figure: validation against wall-clock minutes (issue 36, item 6).

Reads every committed run of :mod:`skytwin.experiments.race`
(``<train_dir>/race/<suite>/<recipe>/seed-<s>_eval.csv``, whose rows carry the wall time
``wall_s`` of each validation) and draws, per suite (a row) and recipe (a colour), the
validation on the 10 validation cities against the run's minutes: (a) the share of
missions completed, (b) the mean return, (c) the mean mission time. A run's value at a
minute is its last validation by then (a step curve: what the run would ship if stopped
there); the line is the mean over runs, the band their range.

Writes ``fig_race.png`` and ``fig_race.csv`` (suite, recipe, minute, runs, per key the
mean, min and max). No committed run at all raises
:class:`~skytwin.experiments.common.MissingDataError`.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import Budget, MissingDataError, out_dir, write_csv
from skytwin.experiments.race import MINUTES, RACE, RECIPES, SUITES

NAME = "fig_race"
KEYS = ("completion_rate", "return_mean", "mission_time_s_mean")
LABELS = ("(a) validation completed", "(b) validation return", "(c) validation mission time [s]")
GRID_MIN = np.linspace(0.0, MINUTES, 101)
"""The minutes the curves are read at."""
STATS = ("mean", "min", "max")
COLORS = {"td3-1": "tab:blue", "td3-16": "tab:orange", "ppo-64": "tab:green"}


def run_validations(path: Path) -> dict[str, np.ndarray]:
    """One run's ``eval.csv`` as columns: ``minutes`` and :data:`KEYS`."""
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    out = {"minutes": np.array([float(r["wall_s"]) / 60.0 for r in rows])}
    for key in KEYS:
        out[key] = np.array([float(r.get(key) or "nan") for r in rows])
    return out


def held(minutes: np.ndarray, values: np.ndarray, grid: np.ndarray = GRID_MIN) -> np.ndarray:
    """The last value at or before each grid minute (NaN before the first validation)."""
    index = np.searchsorted(minutes, grid, side="right") - 1
    return np.where(index >= 0, values[np.maximum(index, 0)], np.nan)


def _suite_curves(train_dir: Path, suite: str) -> dict[str, dict]:
    curves = {}
    for recipe in RECIPES:
        paths = sorted((train_dir / RACE / suite / recipe).glob("seed-*_eval.csv"))
        runs = [run_validations(p) for p in paths]
        if not runs:
            continue
        c = {"runs": len(runs)}
        for key in KEYS:
            stack = np.array([held(r["minutes"], r[key]) for r in runs])
            with np.errstate(all="ignore"):
                c[key] = (np.nanmean(stack, 0), np.nanmin(stack, 0), np.nanmax(stack, 0))
        curves[recipe] = c
    return curves


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Load every committed race run and write the curve CSV.

    Raises:
        MissingDataError: no suite has a race run.
    """
    import warnings

    budget = budget or Budget()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the all-NaN minutes before any
        curves = {s: c for s in SUITES if (c := _suite_curves(Path(budget.train_dir), s))}
    if not curves:
        raise MissingDataError(f"no race runs under {Path(budget.train_dir) / RACE}")
    rows = []
    for suite, recipes in curves.items():
        for recipe, c in recipes.items():
            for i, minute in enumerate(GRID_MIN):
                row = {"suite": suite, "recipe": recipe, "minute": round(minute, 2)}
                row["runs"] = c["runs"]
                for key in KEYS:
                    row |= {f"{key}_{s}": c[key][j][i] for j, s in enumerate(STATS)}
                rows.append(row)
    write_csv(rows, out_dir(out) / f"{NAME}.csv")
    return {"curves": curves}


def plot(results: dict, out: str | Path | None = None) -> Path:
    """One row per suite: (a) completed, (b) return, (c) mission time, against minutes."""
    from skytwin.experiments.figures.plotting import plt, save

    curves = results["curves"]
    fig, axes = plt.subplots(
        len(curves), 3, figsize=(15, 4.0 * len(curves)), squeeze=False, layout="constrained"
    )
    for row, (suite, recipes) in zip(axes, curves.items(), strict=True):
        for ax, key, label in zip(row, KEYS, LABELS, strict=True):
            for recipe, c in recipes.items():
                mean, low, high = c[key]
                name = f"{recipe}: {RECIPES[recipe].what} ({c['runs']} runs)"
                ax.step(GRID_MIN, mean, where="post", color=COLORS[recipe], lw=1.4, label=name)
                ax.fill_between(GRID_MIN, low, high, step="post", color=COLORS[recipe], alpha=0.2)
            ax.set(xlabel="training wall time [min], one core", ylabel=label.split(") ")[1])
            ax.set_title(f"{label}, {suite}", fontsize=10)
            ax.grid(alpha=0.3)
        row[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("The race: validation (10 cities) against minutes; mean over runs, band the range")
    return save(fig, out_dir(out) / f"{NAME}.png")
