"""Where learning has room: mission time over the oracle's against data volume per GU.

For each data volume (5 to 100 Mbit per GU) the methods of the budget (default: the
fixed rule ``scripted-ego-link``, the safe glide ``scripted-ego-glide-safe`` (the best
classical method on ``regulated-heavy``), ``planner-free``, ``planner-twin`` and the
shipped residual learners ``*-ego-res``) and ``planner-oracle`` fly the same held-out
cities of the config (``skytwin figure room --suite regulated`` for the 120 m ceiling
and dense blocks). Each point: the mean over the cities both completed of the method's mission
time / the oracle's, with its 95 % t-interval, and the completion rate. A ratio near 1
leaves nothing to learn; the gap above 1 is what the twin and learning can win.

Budget: ``budget.points`` points (default :data:`DEFAULT_POINTS`: 5, 50 and 100 Mbit)
and at most :data:`MAX_SCENARIOS` cities a point (the oracle plans for seconds a city),
so that ``skytwin reproduce`` holds its plan.

Writes ``fig_room.png`` and ``fig_room.csv`` (one row per point and method).
"""

from __future__ import annotations

from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, grid_points, mean_ci, out_dir, write_csv
from skytwin.experiments.statistics.runstats import scenario_key

NAME = "fig_room"
KNOB = "data_mbit"
VALUES = (5.0, 10.0, 25.0, 50.0, 100.0)
ANCHOR = 50.0
ORACLE = "planner-oracle"
DEFAULT_POINTS = 3
MAX_SCENARIOS = 20
DEFAULT_METHODS = (
    "scripted-ego-link", "scripted-ego-glide-safe", "planner-free", "planner-twin",
    "dt-td3-ego-res", "td3-ego-res",
)  # fmt: skip


def _methods(budget: Budget) -> list[str]:
    chosen = budget.methods or tuple(m for m in DEFAULT_METHODS if budget.policy_exists(m))
    return [m for m in chosen if m != ORACLE]


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly every method and the oracle at each point; write the CSV rows."""
    import dataclasses

    from skytwin.experiments.common import sweep_rows

    budget = budget or Budget()
    values = grid_points(VALUES, budget.points or DEFAULT_POINTS, ANCHOR)
    methods = _methods(budget)
    scenarios = min(budget.scenarios, MAX_SCENARIOS)
    flown = dataclasses.replace(budget, methods=(ORACLE, *methods), scenarios=scenarios)
    by = sweep_rows(cfg or Config(), KNOB, values, flown)
    rows = [_row(v, m, by[(v, m)], by[(v, ORACLE)]) for v in values for m in methods]
    write_csv(rows, out_dir(out) / f"{NAME}.csv")
    return rows


def _row(value: float, method: str, rows: list[dict], oracle: list[dict]) -> dict:
    """One point of one method: ratio to the oracle over the cities both completed."""
    ref = {scenario_key(r): r for r in oracle if r.get("completed")}
    ratios = [
        r["mission_time_s"] / ref[scenario_key(r)]["mission_time_s"]
        for r in rows
        if r.get("completed") and scenario_key(r) in ref
    ]
    mean, half, _ = mean_ci(ratios)
    return {
        KNOB: value,
        "method": method,
        "missions": len(rows),
        "completion_rate": sum(bool(r.get("completed")) for r in rows) / max(len(rows), 1),
        "oracle_completion_rate": len(ref) / max(len(oracle), 1),
        "both_completed": len(ratios),
        "time_over_oracle_mean": mean,
        "time_over_oracle_ci95": half,
    }


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Mission time / oracle and completion against data volume per GU [Mbit]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = out_dir(out) / f"{NAME}.png"
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for method in dict.fromkeys(r["method"] for r in results):
        rows = [r for r in results if r["method"] == method]
        x = [r[KNOB] for r in rows]
        y = [r["time_over_oracle_mean"] for r in rows]
        e = [r["time_over_oracle_ci95"] or 0.0 for r in rows]
        ax.errorbar(x, y, yerr=e, marker="o", capsize=3, label=method)
        bx.plot(x, [r["completion_rate"] for r in rows], marker="o", label=method)
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set(xscale="log", xlabel="data volume per GU [Mbit]", ylabel="mission time / oracle's",
           title="Where learning has room (cities both completed)")  # fmt: skip
    bx.set(xscale="log", xlabel="data volume per GU [Mbit]", ylabel="completion rate",
           ylim=(0, 1.05), title="Completed missions")  # fmt: skip
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
