"""The paper's three sweeps (mission time against data size, GUs, obstacles) as data.

Each :class:`Sweep` is one of the paper's figures: a knob of the scenario, the values it
takes and the default scenario's value among them. At each point every method of the
budget (the four learned ones and the two planners) flies deterministically on the same
held-out scenarios (>= 50 in the full budget): the mean mission time with its 95 % CI
(failed missions counted at the 600 s limit; the CSV also has the mean over completed
missions only) and the completion rate; the CSV has one row per point and method with
the number of missions, completed, failed and crashed ones
(:func:`skytwin.experiments.common.summarize`). Writes ``<name>.png`` and ``<name>.csv``.

Why data: the three figures differ only in these fields, so a fourth sweep is an entry
here, not a module (``skytwin.experiments.registry`` lists the figures).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, grid_points, out_dir, run_sweep, write_csv


@dataclass(frozen=True)
class Sweep:
    """One sweep figure: its file name, the knob, the values and the labels."""

    name: str
    """File stem of the CSV and PNG (``fig_users``)."""
    knob: str
    """The scenario knob (``skytwin.experiments.common.point_config``)."""
    values: tuple[float, ...]
    """The knob's values, in the order plotted."""
    anchor: float | None
    """The paper's default scenario's value (kept when the budget thins the grid)."""
    axis_label: str
    title: str

    def run(self, cfg: Config | None = None, out: str | Path | None = None, budget=None):
        """Fly the sweep (points of ``values`` picked by ``budget.points``); write the CSV."""
        budget = budget or Budget()
        points = grid_points(self.values, budget.points, self.anchor)
        rows = run_sweep(cfg or Config(), self.knob, points, budget)
        write_csv(rows, out_dir(out) / f"{self.name}.csv")
        return rows

    def plot(self, results: list[dict], out: str | Path | None = None) -> Path:
        """Mission time and completion rate against the knob."""
        from skytwin.experiments.figures.plotting import plot_sweep

        path = out_dir(out) / f"{self.name}.png"
        return plot_sweep(results, self.knob, self.axis_label, path, self.title)


SWEEPS = {
    "datasize": Sweep(
        "fig_datasize", "data_mbit", (5.0, 10.0, 15.0, 20.0, 25.0), 10.0,
        "data volume per GU [Mbit]",
        "Mission time against data volume per GU (10 GUs, 8 buildings)",
    ),
    "users": Sweep(
        "fig_users", "users", (5, 10, 15, 20), 10, "number of GUs",
        "Mission time against the number of GUs (8 buildings, 10 Mbit)",
    ),
    "obstacles": Sweep(
        "fig_obstacles", "obstacle_ratio", (0.02, 0.04, 0.06, 0.08, 0.10), None,
        "obstacle volume ratio",
        "Mission time against obstacle volume ratio (10 GUs, 10 Mbit)",
    ),
}  # fmt: skip
"""Figure name -> its sweep (the paper's Figs. of section V-C)."""
