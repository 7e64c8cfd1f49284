"""A suite's card: completion, crash-free share and mission time / oracle of every method.

Reads the suite's committed evaluations (nothing is flown): ``results/evaluation/<suite>/
<method>.json`` (``skytwin evaluate --suite S --json``) and, for learned methods flown
over several training runs, ``results/evaluation/<suite>/seeds/<method>.json``
(``skytwin evaluate --runs all``). The suite is the one whose seed block the config has
(``--suite``). Per method:

- completion and crash-free shares of every (run, city) mission, with Wilson 95 %
  intervals (``scipy.stats.binomtest``);
- mission time / oracle over the missions both completed, mean and 95 % t-interval;
- the normalised score (oracle time / method time, 0 for a failed mission,
  :mod:`skytwin.experiments.statistics.runstats`): its IQM with a bootstrap interval
  over runs where there are several runs.

Writes ``fig_card.png`` and ``fig_card.csv``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import Budget, MissingDataError, mean_ci, out_dir, write_csv

NAME = "fig_card"
ORACLE = "planner-oracle"


def suite_of(cfg: Config) -> str:
    """The suite whose seed block ``cfg`` has (``paper`` for block 0)."""
    from skytwin.suites import load_suite, suite_names

    for name in suite_names():
        if load_suite(name).config.mission.seed_block == cfg.mission.seed_block:
            return name
    return "paper"


def evaluation_folder(suite: str) -> Path:
    """Where a suite's evaluations are committed (the paper's: the top folder)."""
    from skytwin.paths import results_dir

    base = results_dir() / "evaluation"
    return base if suite == "paper" else base / suite


def _evaluation(path: Path, key: str) -> dict | None:
    """The JSON object of ``path`` if it is an evaluation (an object holding ``key``)."""
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    return body if isinstance(body, dict) and key in body else None


def load_runs(folder: Path) -> dict[str, list[list[dict]]]:
    """method -> scenario rows of each of its runs (a single evaluation is one run).

    An evaluation is ``<method>.json`` holding ``scenarios`` (``evaluate --json``) or
    ``seeds/<method>.json`` holding ``runs`` (``evaluate --runs all``); any other file
    there (a note, a summary, a file that is not JSON) is not an evaluation and is skipped
    (``evaluate --json`` writes through a temporary file, so a half-written evaluation
    does not occur).
    """
    out: dict[str, list[list[dict]]] = {}
    for path in sorted(folder.glob("*.json")):
        if (body := _evaluation(path, "scenarios")) is not None:
            out[path.stem] = [body["scenarios"]]
    for path in sorted((folder / "seeds").glob("*.json")):
        if (body := _evaluation(path, "runs")) is not None:
            out[path.stem] = [r["scenarios"] for r in body["runs"].values()]
    return out


def _wilson(k: int, n: int) -> tuple[float, float]:
    from scipy.stats import binomtest

    if n == 0:
        return float("nan"), float("nan")
    ci = binomtest(k, n).proportion_ci(0.95, method="wilson")
    return float(ci.low), float(ci.high)


def card_row(method: str, runs: list[list[dict]], oracle: list[dict]) -> dict:
    """One method's line of the card (see the module docstring)."""
    from skytwin.experiments.statistics.runstats import iqm_interval, scenario_key, score_matrix

    ref = {scenario_key(r): r for r in oracle}
    flat = [r for run in runs for r in run]
    done = sum(bool(r["completed"]) for r in flat)
    safe = sum(r["crashes"] == 0 for r in flat)
    ratios = [
        r["mission_time_s"] / ref[scenario_key(r)]["mission_time_s"]
        for r in flat
        if r["completed"] and ref.get(scenario_key(r), {}).get("completed")
    ]
    ratio, half, _ = mean_ci(ratios)
    stat = iqm_interval(score_matrix(runs, oracle, method), np.random.default_rng(0))
    return {
        "method": method, "runs": len(runs), "missions": len(flat),
        "completion": done / len(flat), "completion_ci": _wilson(done, len(flat)),
        "crash_free": safe / len(flat), "crash_free_ci": _wilson(safe, len(flat)),
        "time_over_oracle": ratio, "time_over_oracle_ci95": half,
        "score_iqm": stat["iqm"], "score_low": stat["low"], "score_high": stat["high"],
    }  # fmt: skip


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """The card of the config's suite from its committed evaluations; writes the CSV."""
    suite = suite_of(cfg or Config())
    runs = load_runs(evaluation_folder(suite))
    if ORACLE not in runs:
        raise MissingDataError(
            f"no {ORACLE} evaluation for suite {suite!r} in {evaluation_folder(suite)}: "
            f"skytwin evaluate --method {ORACLE} --suite {suite} --json ..."
        )
    oracle = runs[ORACLE][0]
    rows = [card_row(m, r, oracle) | {"suite": suite} for m, r in runs.items() if m != ORACLE]
    rows.sort(key=lambda r: -r["score_iqm"])
    flat = [
        {k: (f"{v[0]:.4f}..{v[1]:.4f}" if isinstance(v, tuple) else v) for k, v in r.items()}
        for r in rows
    ]
    write_csv(flat, out_dir(out) / f"{NAME}.csv")
    return rows


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Three panels: completion, crash-free share, mission time / oracle (with intervals)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = out_dir(out) / f"{NAME}.png"
    names = [r["method"] for r in results]
    y = np.arange(len(names))
    fig, axes = plt.subplots(1, 3, figsize=(13, 0.45 * len(names) + 1.6), sharey=True)
    for ax, key, label in zip(
        axes, ("completion", "crash_free"), ("completion", "crash-free share"), strict=False
    ):
        lo = [r[key] - r[f"{key}_ci"][0] for r in results]
        hi = [r[f"{key}_ci"][1] - r[key] for r in results]
        ax.errorbar([r[key] for r in results], y, xerr=[lo, hi], fmt="o", capsize=3)
        ax.set(xlabel=label, xlim=(0, 1.02))
    ax = axes[2]
    ax.errorbar(
        [r["time_over_oracle"] for r in results],
        y,
        xerr=[r["time_over_oracle_ci95"] or 0 for r in results],
        fmt="o",
        capsize=3,
    )
    ax.axvline(1.0, color="grey", lw=0.8, ls="--")
    ax.set(xlabel="mission time / oracle's (both completed)")
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()  # the best score on top
    suite = results[0]["suite"] if results else "?"
    fig.suptitle(f"Suite {suite}: every method on its held-out cities")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
