"""Paper Fig. "served GUs and collisions": both per training episode, four methods.

Same logs and style as :mod:`experiments.fig_convergence` (trailing mean over 20
episodes, band of half the std). A *collision* here is what the paper's r1 penalises:
an averted collision (the shield cancelled the move) plus a crash (the move hit a true
building); the CSV and the dashed lines also give crashes alone, since a crash is the
failure the twin is meant to prevent.

Writes ``fig_served_collisions.png`` and ``fig_served_collisions.csv``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.common import LEARNED_METHODS, Budget, out_dir, write_csv
from experiments.logs import curve_rows, load_training_logs
from skytwin.config import Config

NAME = "fig_served_collisions"
WINDOW = 20
KEYS = ("gus_served", "collisions", "crashes", "averted_collisions")


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Load the training logs, add ``collisions``, write the curve CSV.

    Raises:
        FileNotFoundError: none of the four methods has a training log.
    """
    budget = budget or Budget()
    logs = load_training_logs(budget.train_dir, LEARNED_METHODS)
    if not logs:
        raise FileNotFoundError(f"no training log <method>.csv in {budget.train_dir}")
    for cols in logs.values():
        size = cols["episode"].size
        averted = cols.get("averted_collisions", np.zeros(size))
        cols["collisions"] = averted + cols.get("crashes", np.zeros(size))
    write_csv(curve_rows(logs, KEYS, WINDOW), out_dir(out) / f"{NAME}.csv")
    return {"logs": logs, "window": WINDOW}


def plot(results: dict, out: str | Path | None = None) -> Path:
    """Two panels: (a) served GUs, (b) collisions (crashes alone dashed)."""
    from experiments.common import rolling
    from experiments.plotting import plot_curves, plt, save, style

    logs, window = results["logs"], results["window"]
    fig, (ax_s, ax_c) = plt.subplots(1, 2, figsize=(11, 4.2))
    plot_curves(ax_s, logs, "gus_served", window, "GUs served per episode")
    plot_curves(ax_c, logs, "collisions", window, "collisions per episode (averted + crashes)")
    for method, cols in logs.items():
        if "crashes" in cols:
            mean, _ = rolling(cols["crashes"], window)
            ax_c.plot(cols["episode"], mean, color=style(method)["color"], ls=(0, (2, 2)), lw=0.9)
    ax_s.set_title("(a) served GUs", fontsize=10)
    ax_c.set_title("(b) collisions; thin dashed: crashes only", fontsize=10)
    ax_s.legend(fontsize=7, loc="lower right")
    return save(fig, out_dir(out) / f"{NAME}.png")
