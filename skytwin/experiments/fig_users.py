"""Paper Fig. "mission time vs number of GUs": K from 5 to 20.

Each point: every method of the budget (the four learned ones and the two planners)
flown deterministically on the same held-out scenarios (>= 50 in the full budget), the
mean mission time with its 95% CI (failed missions counted at the 600 s limit; the CSV
also has the mean over completed missions only) and the completion rate. The CSV has
one row per point and method with the number of missions, completed, failed and
crashed ones (see :func:`experiments.common.summarize`).

Writes ``fig_users.png`` and ``fig_users.csv``.
"""

from __future__ import annotations

from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, grid_points, out_dir, run_sweep, write_csv

NAME = "fig_users"
KNOB = "users"
VALUES = (5, 10, 15, 20)
ANCHOR = 10  # the paper's default scenario


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly the sweep (points of ``VALUES`` picked by ``budget.points``); write the CSV."""
    budget = budget or Budget()
    rows = run_sweep(cfg or Config(), KNOB, grid_points(VALUES, budget.points, ANCHOR), budget)
    write_csv(rows, out_dir(out) / f"{NAME}.csv")
    return rows


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Mission time and completion rate against number of GUs."""
    from skytwin.experiments.plotting import plot_sweep

    path = out_dir(out) / f"{NAME}.png"
    return plot_sweep(
        results,
        KNOB,
        "number of GUs",
        path,
        "Mission time against the number of GUs (8 buildings, 10 Mbit)",
    )
