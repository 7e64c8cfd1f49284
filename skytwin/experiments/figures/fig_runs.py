"""Methods over training runs: IQM of the normalised score and P(improvement) of the pairs.

Reads committed evaluations (nothing is flown) of the config's suite (``--suite``):

- ``paper``: the study of the paper's claims (:mod:`skytwin.experiments.tables.study`: its
  runs, the oracle and the yardsticks; DT / no DT, TD3 / DDPG, learner / yardstick);
- another suite: ``results/evaluation/<suite>/`` with its runs in ``seeds/``
  (:mod:`skytwin.experiments.tables.hard`: DT / no DT and TD3 / DDPG of the hard recipes).

Left panel: each method's IQM of oracle time / method time (0 for a failed mission) with
its 95 % bootstrap interval over runs, its mean score beside it, and on its right the
share of completed and of crash-free missions (the runs' range). The methods are ranked
by the **mean** score, where a failed mission scores 0: the IQM trims the lowest quarter
of the scores, so a method that fails up to 25 % of its missions can top an IQM ranking
(``scripted-ego-glide`` on ``regulated-heavy``: 93 % completed). Right panel: P(A > B)
with its interval; 0.5 is no difference. The statistics are
:func:`skytwin.experiments.tables.hard.run_stats` (the run tables' too).
Writes ``fig_runs.png`` and ``fig_runs.csv`` (per method: ``mean``, the IQM as ``value``
with ``low`` / ``high``, and the runs' ``completed_min`` .. ``completed_max`` and
``crash_free_min`` .. ``crash_free_max``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import MissingDataError, out_dir, write_csv

NAME = "fig_runs"


def run(cfg: Config | None = None, out: str | Path | None = None) -> list[dict]:
    """The statistics of the config's suite; writes the CSV."""
    from skytwin.experiments.figures.fig_card import evaluation_folder, load_runs, suite_of
    from skytwin.experiments.tables import hard, study

    suite = suite_of(cfg or Config())
    if suite == "paper":
        runs, pairs = study.study_runs(), study.pairs()
    else:
        runs, pairs = load_runs(evaluation_folder(suite)), hard.DT_PAIRS + hard.ALGO_PAIRS
    rows = [r | {"suite": suite} for r in hard.run_stats(runs, pairs)]
    if not rows:
        raise MissingDataError(
            f"no evaluations over runs with the oracle for suite {suite!r} "
            f"({evaluation_folder(suite)}): skytwin evaluate --method M --suite {suite} --runs all"
        )
    write_csv([_flat(r) for r in rows], out_dir(out) / f"{NAME}.csv")
    return rows


def _flat(row: dict) -> dict:
    method = row["kind"] == "method"
    label = row["name"] if method else f"{row['a']} > {row['b']}"
    runs = row["runs"] if method else "{} / {}".format(*row["runs"])
    ends = (("min", 0), ("max", 1))
    shares = {f"{k}_{end}": row[k][i] if method else ""
              for k in ("completed", "crash_free") for end, i in ends}  # fmt: skip
    return {"suite": row["suite"], "kind": row["kind"], "name": label, "runs": runs,
            "mean": row["mean"] if method else "", "value": row["value"], "low": row["low"],
            "high": row["high"]} | shares  # fmt: skip


def _panel(ax, rows: list[dict], labels: list[str]) -> None:
    y = np.arange(len(rows))
    v = np.array([r["value"] for r in rows])
    low = np.array([r["low"] for r in rows])
    high = np.array([r["high"] for r in rows])
    has = ~np.isnan(low)
    # a percentile interval need not hold its point (and equal runs round): clip at 0
    err = np.maximum(0.0, [v[has] - low[has], high[has] - v[has]])
    ax.errorbar(v[has], y[has], xerr=err, fmt="o", capsize=3, label="IQM, 95 % interval")
    ax.plot(v[~has], y[~has], "s", color="grey", label="IQM, one run (no interval)")
    ax.set_yticks(y, labels)
    ax.invert_yaxis()


def _shares(ax, rows: list[dict]) -> None:
    """Each method's mean score (the rank) on ``ax``, its completed and crash-free shares
    as labels on the right."""
    from skytwin.experiments.tables.hard import share_span

    y = np.arange(len(rows))
    ax.plot([r["mean"] for r in rows], y, "x", color="tab:red", label="mean score (the rank)")
    right = ax.twinx()
    right.set_ylim(ax.get_ylim())
    right.set_yticks(y, [f"completed {share_span(r['completed'])}, "
                         f"crash-free {share_span(r['crash_free'])}" for r in rows])  # fmt: skip


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Two panels: IQM and mean score per method, ranked by the mean, with its completed
    and crash-free shares; P(A > B) per pair (each with its interval)."""
    from skytwin.experiments.figures.plotting import plt, save

    methods = [r for r in results if r["kind"] == "method"]
    pairs = [r for r in results if r["kind"] == "pair"]
    height = 0.42 * max(len(methods), len(pairs)) + 1.8
    fig, (left, right) = plt.subplots(1, 2, figsize=(19, height))
    _panel(left, methods, [f"{r['name']} ({r['runs']})" for r in methods])
    _shares(left, methods)
    left.set(xlabel="oracle time / method time (0: failed), runs in brackets; "
             "ranked by the mean score")  # fmt: skip
    left.legend(loc="best", fontsize=8)
    if pairs:
        _panel(right, pairs, [f"{r['a']} > {r['b']}" for r in pairs])
        right.axvline(0.5, color="grey", lw=0.8, ls="--")
        right.set(xlabel="P(A > B) over runs and cities (0.5: no difference)", xlim=(0, 1))
    suite = results[0]["suite"] if results else "?"
    fig.suptitle(f"Suite {suite}: methods over training runs (95 % bootstrap intervals)")
    fig.tight_layout()
    return save(fig, out_dir(out) / f"{NAME}.png")
