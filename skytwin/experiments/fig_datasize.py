"""Paper Fig. "mission time vs data size": data volume per GU from 5 to 25 Mbit.

Each point: every method of the budget (the four learned ones and the two planners)
flown deterministically on the same held-out scenarios (>= 50 in the full budget), the
mean mission time with its 95% CI (failed missions counted at the 600 s limit; the CSV
also has the mean over completed missions only) and the completion rate. The CSV has
one row per point and method with the number of missions, completed, failed and
crashed ones (see :func:`experiments.common.summarize`).

Writes ``fig_datasize.png`` and ``fig_datasize.csv``.
"""

from __future__ import annotations

from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, grid_points, out_dir, run_sweep, write_csv

NAME = "fig_datasize"
KNOB = "data_mbit"
VALUES = (5.0, 10.0, 15.0, 20.0, 25.0)
ANCHOR = 10.0  # the paper's default scenario


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly the sweep (points of ``VALUES`` picked by ``budget.points``); write the CSV."""
    budget = budget or Budget()
    rows = run_sweep(cfg or Config(), KNOB, grid_points(VALUES, budget.points, ANCHOR), budget)
    write_csv(rows, out_dir(out) / f"{NAME}.csv")
    return rows


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Mission time and completion rate against data volume per GU [Mbit]."""
    from skytwin.experiments.plotting import plot_sweep

    path = out_dir(out) / f"{NAME}.png"
    return plot_sweep(
        results,
        KNOB,
        "data volume per GU [Mbit]",
        path,
        "Mission time against data volume per GU (10 GUs, 8 buildings)",
    )
