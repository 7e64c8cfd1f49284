"""Paper Fig. "served GUs and collisions": both per training episode, four methods.

Same logs and style as :mod:`skytwin.experiments.figures.fig_convergence` (trailing mean over 20
episodes, band of half the std). A *collision* here is what the paper's r1 penalises:
an averted collision (the shield cancelled the move) plus a crash (the move hit a true
building); the CSV and the dashed lines also give crashes alone, since a crash is the
failure the twin is meant to prevent.

Writes ``fig_served_collisions.png`` and ``fig_served_collisions.csv``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import Budget, out_dir, write_csv
from skytwin.experiments.figures.fig_convergence import grouped_logs
from skytwin.experiments.statistics.logs import curve_rows

NAME = "fig_served_collisions"
WINDOW = 20
KEYS = ("gus_served", "collisions", "crashes", "averted_collisions")


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Load the training logs, add ``collisions``, write the curve CSV.

    Raises:
        FileNotFoundError: no method of any group has a training log.
    """
    budget = budget or Budget()
    groups = grouped_logs(budget.train_dir)
    logs = {m: cols for group in groups.values() for m, cols in group.items()}
    for cols in logs.values():
        size = cols["episode"].size
        averted = cols.get("averted_collisions", np.zeros(size))
        cols["collisions"] = averted + cols.get("crashes", np.zeros(size))
    write_csv(curve_rows(logs, KEYS, WINDOW), out_dir(out) / f"{NAME}.csv")
    return {"logs": logs, "groups": groups, "window": WINDOW}


def plot(results: dict, out: str | Path | None = None) -> Path:
    """Per group a row of two panels: (a) served GUs, (b) collisions (crashes dashed)."""
    from skytwin.experiments.figures.plotting import plt, save

    groups = results.get("groups") or {"paper": results["logs"]}
    fig, axes = plt.subplots(
        len(groups),
        2,
        figsize=(11, 4.2 * len(groups)),
        squeeze=False,
        layout="constrained",
    )
    for (ax_s, ax_c), (name, logs) in zip(axes, groups.items(), strict=True):
        _draw_group(ax_s, ax_c, logs, results["window"])
        ax_s.set_title(f"(a) served GUs, {name}", fontsize=10)
        ax_c.set_title(f"(b) collisions, {name}; thin dashed: crashes only", fontsize=10)
    return save(fig, out_dir(out) / f"{NAME}.png")


def _draw_group(ax_s, ax_c, logs: dict, window: int) -> None:
    from skytwin.experiments.common import rolling
    from skytwin.experiments.figures.plotting import plot_curves, style

    plot_curves(ax_s, logs, "gus_served", window, "GUs served per episode")
    plot_curves(ax_c, logs, "collisions", window, "collisions per episode (averted + crashes)")
    for method, cols in logs.items():
        if "crashes" in cols:
            mean, _ = rolling(cols["crashes"], window)
            ax_c.plot(cols["episode"], mean, color=style(method)["color"], ls=(0, (2, 2)), lw=0.9)
    ax_s.legend(fontsize=7, loc="lower right")
