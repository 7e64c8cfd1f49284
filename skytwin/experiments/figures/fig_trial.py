"""The paper's Figs. 5 and 6 over training runs: the fair trial's curves (issue 35, item 4).

Reads every run ``<train_dir>/<method>/seed-<s>.csv`` (the per-episode logs that
``ship_seeds`` commits beside ``models/<method>/seed-<s>.pt``) of the paper's four methods
and, in a second row, of the one-change variants (``methods.ONE_CHANGES``) that have runs.
As the paper draws its curves: a trailing window of 20 episodes; here the curve is the
mean over runs of each run's trailing mean, and the band is half the standard deviation
of every value in the window, pooled over the runs (so it holds the spread within a run
and between runs). Episodes past the shortest run of a method are not drawn. The panels:
(a) episode reward (Fig. 5), (b) GUs served and (c) collisions, averted plus crashes
(Fig. 6). DT against no DT and TD3 against DDPG read off the four styles.

Writes ``fig_trial.png`` and ``fig_trial.csv`` (method, episode, runs, and per key the
mean and the half band). A method without runs is left out; with none at all the figure
raises :class:`~skytwin.experiments.common.MissingDataError`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import (
    LEARNED_METHODS,
    Budget,
    MissingDataError,
    out_dir,
    rolling,
    write_csv,
)
from skytwin.experiments.statistics.logs import load_training_logs
from skytwin.methods import METHODS

NAME = "fig_trial"
WINDOW = 20
KEYS = ("episode_return", "gus_served", "collisions")
GROUPS = {
    "the paper's four": LEARNED_METHODS,
    "one change each": tuple(name for name, m in METHODS.items() if m.one_change),
}


def seed_logs(train_dir: str | Path, method: str) -> list[dict]:
    """Every run ``<train_dir>/<method>/seed-<s>.csv`` as numeric columns, by seed."""
    folder = Path(train_dir) / method
    names = sorted(p.stem for p in folder.glob("seed-*.csv") if not p.stem.endswith("_eval"))
    runs = load_training_logs(folder, names)
    for cols in runs.values():
        size = cols["episode"].size
        cols["collisions"] = cols.get("averted_collisions", np.zeros(size)) + cols.get(
            "crashes", np.zeros(size)
        )
    return [runs[n] for n in names if n in runs]


def over_runs(runs: list[np.ndarray], window: int = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Mean over runs of each run's trailing mean, and the pooled std of the window.

    Args:
        runs: per run, (N_r,) per-episode values; the first min(N_r) episodes are used.
        window: the trailing window [episodes].

    Returns:
        (N,) means and (N,) standard deviations of every value in the window of every run.
    """
    n = min(r.size for r in runs)
    stats = [rolling(np.asarray(r[:n], dtype=float), window) for r in runs]
    means = np.array([m for m, _ in stats])
    stds = np.array([s for _, s in stats])
    mean = means.mean(axis=0)
    pooled = np.sqrt(np.mean(stds**2 + (means - mean) ** 2, axis=0))
    return mean, pooled


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Load every method's runs and write the curve CSV.

    Raises:
        MissingDataError: no method of any group has a run.
    """
    budget = budget or Budget()
    groups = {}
    for group, methods in GROUPS.items():
        found = {m: seed_logs(budget.train_dir, m) for m in methods}
        if found := {m: runs for m, runs in found.items() if runs}:
            groups[group] = found
    if not groups:
        raise MissingDataError(
            f"no training runs <method>/seed-<s>.csv of the paper's four in {budget.train_dir}"
        )
    curves = {g: {m: _curves(runs) for m, runs in ms.items()} for g, ms in groups.items()}
    write_csv(_rows(curves), out_dir(out) / f"{NAME}.csv")
    return {"curves": curves, "window": WINDOW}


def _curves(runs: list[dict]) -> dict:
    n = min(r["episode"].size for r in runs)
    out = {"episode": np.arange(1, n + 1), "runs": len(runs)}
    for key in KEYS:
        out[key] = over_runs([r[key] for r in runs])
    return out


def _rows(curves: dict) -> list[dict]:
    rows = []
    for methods in curves.values():
        for method, c in methods.items():
            for i, episode in enumerate(c["episode"]):
                row = {"method": method, "episode": int(episode), "runs": c["runs"]}
                for key in KEYS:
                    row |= {f"{key}_mean": c[key][0][i], f"{key}_halfstd": c[key][1][i] / 2}
                rows.append(row)
    return rows


def plot(results: dict, out: str | Path | None = None) -> Path:
    """One row per group: (a) reward, (b) GUs served, (c) collisions, over runs."""
    from skytwin.experiments.figures.plotting import plt, save, style

    curves = results["curves"]
    fig, axes = plt.subplots(
        len(curves), 3, figsize=(15, 4.0 * len(curves)), squeeze=False, layout="constrained"
    )
    labels = ("(a) episode reward", "(b) GUs served", "(c) collisions (averted + crashes)")
    for row, (group, methods) in zip(axes, curves.items(), strict=True):
        for ax, key, label in zip(row, KEYS, labels, strict=True):
            for method, c in methods.items():
                mean, std = c[key]
                st = style(method)
                name = f"{st['label']} ({c['runs']} run{'s' * (c['runs'] > 1)})"
                ax.plot(c["episode"], mean, color=st["color"], ls=st["ls"], lw=1.4, label=name)
                low = mean - std / 2 if key == "episode_return" else np.maximum(mean - std / 2, 0)
                ax.fill_between(c["episode"], low, mean + std / 2, color=st["color"], alpha=0.2)
            ax.set(xlabel="training episode", ylabel=label.split(") ")[1])
            ax.set_title(f"{label}, {group}", fontsize=10)
            ax.grid(alpha=0.3)
        row[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Training over runs: mean of the runs' 20-episode means, band half the pooled std")
    return save(fig, out_dir(out) / f"{NAME}.png")
