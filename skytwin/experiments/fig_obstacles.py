"""Paper Fig. "mission time vs obstacle ratio": building volume / area volume, 0.02 to 0.10.

Each point: every method of the budget (the four learned ones and the two planners)
flown deterministically on the same held-out scenarios (>= 50 in the full budget), the
mean mission time with its 95% CI (failed missions counted at the 600 s limit; the CSV
also has the mean over completed missions only) and the completion rate. The CSV has
one row per point and method with the number of missions, completed, failed and
crashed ones (see :func:`experiments.common.summarize`).

Writes ``fig_obstacles.png`` and ``fig_obstacles.csv``.
"""

from __future__ import annotations

from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, grid_points, out_dir, run_sweep, write_csv

NAME = "fig_obstacles"
KNOB = "obstacle_ratio"
VALUES = (0.02, 0.04, 0.06, 0.08, 0.10)


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly the sweep (points of ``VALUES`` picked by ``budget.points``); write the CSV."""
    budget = budget or Budget()
    rows = run_sweep(cfg or Config(), KNOB, grid_points(VALUES, budget.points), budget)
    write_csv(rows, out_dir(out) / f"{NAME}.csv")
    return rows


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Mission time and completion rate against obstacle volume ratio."""
    from skytwin.experiments.plotting import plot_sweep

    path = out_dir(out) / f"{NAME}.png"
    return plot_sweep(
        results,
        KNOB,
        "obstacle volume ratio",
        path,
        "Mission time against obstacle volume ratio (10 GUs, 10 Mbit)",
    )
