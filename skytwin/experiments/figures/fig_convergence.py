"""Paper Fig. "reward convergence": episode reward over training for the four methods.

Reads the shipped per-episode training logs ``results/train/<method>.csv`` (or those of
``budget.train_dir``), of the paper's four methods and, in a second panel, of our four
``*-ego-safe`` variants (``TRAINED_GROUPS``; a group without any log is left out). As
the paper draws it: each curve is the trailing mean over a sliding window of 20
episodes, the band half the standard deviation over the same window.

Writes ``fig_convergence.png``, ``fig_convergence.csv`` (per method and episode: the raw
return, the smoothed mean and the half std) and ``fig_convergence_summary.csv`` (per
method: episodes, the mean return of the last 50 episodes, and the first episode at
which the smoothed return reaches a threshold common to its group: 80% of the way from
the lowest early mean to the highest final mean over the group's methods; our choice,
the paper gives no number).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import (
    TRAINED_GROUPS,
    Budget,
    MissingDataError,
    out_dir,
    rolling,
    write_csv,
)
from skytwin.experiments.statistics.logs import curve_rows, episodes_to_reach, load_training_logs

NAME = "fig_convergence"
WINDOW = 20
TAIL = 50


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Load the training logs and write the curve and summary CSVs.

    Raises:
        MissingDataError: no method of any group has a training log.
    """
    budget = budget or Budget()
    groups = grouped_logs(budget.train_dir)
    logs = {m: cols for group in groups.values() for m, cols in group.items()}
    out = out_dir(out)
    write_csv(curve_rows(logs, ["episode_return"], WINDOW), out / f"{NAME}.csv")
    summary = [
        row | {"group": name}
        for name, group in groups.items()
        for row in convergence_summary(group, "episode_return")
    ]
    write_csv(summary, out / f"{NAME}_summary.csv")
    return {"logs": logs, "groups": groups, "summary": summary, "window": WINDOW}


def grouped_logs(train_dir: str | Path) -> dict[str, dict[str, dict]]:
    """group -> method -> log columns, for the groups of ``TRAINED_GROUPS`` with a log.

    Raises:
        MissingDataError: no method of any group has a training log.
    """
    groups = {name: load_training_logs(train_dir, ms) for name, ms in TRAINED_GROUPS.items()}
    groups = {name: logs for name, logs in groups.items() if logs}
    if not groups:
        raise MissingDataError(f"no training log <method>.csv in {train_dir}")
    return groups


def convergence_summary(logs: dict[str, dict], key: str) -> list[dict]:
    """Per method: episodes, final mean and std of ``key``, episodes to the threshold."""
    means = {m: rolling(c[key], WINDOW)[0] for m, c in logs.items()}
    early = min(float(m[min(WINDOW, m.size) - 1]) for m in means.values())
    final = max(float(np.mean(c[key][-TAIL:])) for c in logs.values())
    threshold = early + 0.8 * (final - early)
    rows = []
    for method, cols in logs.items():
        tail = cols[key][-TAIL:]
        rows.append(
            {
                "method": method,
                "episodes": int(cols[key].size),
                f"final_{key}_mean": float(np.mean(tail)),
                f"final_{key}_std": float(np.std(tail)),
                "threshold": threshold,
                "episodes_to_threshold": episodes_to_reach(cols[key], threshold, WINDOW),
            }
        )
    return rows


def plot(results: dict, out: str | Path | None = None) -> Path:
    """Draw the smoothed episode reward with its half-std band, one panel per group."""
    from skytwin.experiments.figures.plotting import plot_curves, plt, save

    groups = results.get("groups") or {"paper": results["logs"]}
    fig, axes = plt.subplots(1, len(groups), figsize=(6.5 * len(groups), 4.2), squeeze=False)
    for ax, (name, logs) in zip(axes[0], groups.items(), strict=True):
        plot_curves(ax, logs, "episode_return", results["window"], "episode reward")
        ax.set_title(f"Reward convergence, {name} (mean of 20 episodes, band std/2)", fontsize=10)
        ax.legend(fontsize=7, loc="lower right")
    return save(fig, out_dir(out) / f"{NAME}.png")
