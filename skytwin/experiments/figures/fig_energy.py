"""Joules as well as seconds: mission time against energy per method, and energy per data.

(a) Each method of the budget (default :data:`DEFAULT_METHODS`: the fixed rule, the safe
glide, the recommended learned method for the suite where shipped, ``planner-free`` and
the two references, least time and least energy) flown on the same held-out cities of
the config: its mean mission time against its mean energy per mission (both over the
missions every method completed, so each point averages the same cities), with 95 %
t-intervals; the non-dominated methods (none both faster and more frugal) are joined as
the Pareto front. (b) Energy per mission against data volume per GU (10, 25 and 50 Mbit)
for the rule, ``planner-free`` and the two references, each over its completed missions.

``skytwin figure energy --suite regulated-heavy`` and ``--suite endurance`` are the issue's
two panels of (a); ``reproduce`` draws the config's (the paper's cities by default).
Budget: at most :data:`MAX_SCENARIOS` cities in (a), :data:`DATA_SCENARIOS` a point in (b)
(the energy reference flies three times
the time reference's portfolio, seconds a city). Writes ``fig_energy.png``,
``fig_energy.csv`` (one row per method, panel (a)) and ``fig_energy_data.csv`` (panel (b)).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, mean_ci, out_dir, run_sweep, sweep_rows, write_csv
from skytwin.experiments.statistics.runstats import scenario_key

NAME = "fig_energy"
MAX_SCENARIOS = 10
DEFAULT_METHODS = (
    "scripted-map-narrow", "scripted-ego-glide-safe", "dt-td3-ego-mix", "dt-td3-ego-res",
    "planner-free", "planner-oracle", "planner-oracle-energy",
)  # fmt: skip
DATA_METHODS = ("scripted-map-narrow", "planner-free", "planner-oracle", "planner-oracle-energy")
DATA_MBIT = (10.0, 25.0, 50.0)
DATA_SCENARIOS = 5
"""Cities per point of panel (b)."""


def _methods(budget: Budget, names: tuple[str, ...]) -> tuple[str, ...]:
    return budget.methods or tuple(m for m in names if budget.policy_exists(m))


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly both panels; write their CSVs; return ``{"methods": rows, "data": rows}``."""
    cfg = cfg or Config()
    budget = dataclasses.replace(
        budget or Budget(), scenarios=min((budget or Budget()).scenarios, MAX_SCENARIOS)
    )
    flown = dataclasses.replace(budget, methods=_methods(budget, DEFAULT_METHODS))
    anchor = cfg.mission.data_mbit
    by = sweep_rows(cfg, "data_mbit", [anchor], flown)
    methods = [_method_row(m, by[(anchor, m)], by, anchor) for m in flown.methods]
    data = run_sweep(
        cfg, "data_mbit", list(DATA_MBIT),
        dataclasses.replace(
            budget,
            methods=_methods(budget, DATA_METHODS),
            scenarios=min(budget.scenarios, DATA_SCENARIOS),
        ),
    )  # fmt: skip
    write_csv(methods, out_dir(out) / f"{NAME}.csv")
    write_csv(data, out_dir(out) / f"{NAME}_data.csv")
    return {"methods": methods, "data": data}


def _method_row(method: str, rows: list[dict], by: dict, anchor: float) -> dict:
    """Panel (a): time and energy over the cities every method completed."""
    done = [{scenario_key(r) for r in rs if r.get("completed")} for rs in by.values()]
    shared = set.intersection(*done) if done else set()
    mine = [r for r in rows if scenario_key(r) in shared]
    t_mean, t_ci, n = mean_ci(r["mission_time_s"] for r in mine)
    e_mean, e_ci, _ = mean_ci(r.get("energy_j") for r in mine)
    return {
        "method": method,
        "data_mbit": anchor,
        "missions": len(rows),
        "completion_rate": sum(bool(r.get("completed")) for r in rows) / max(len(rows), 1),
        "cities_all_completed": n,
        "mission_time_s_mean": t_mean,
        "mission_time_s_ci95": t_ci,
        "energy_kj_mean": e_mean / 1e3,
        "energy_kj_ci95": e_ci / 1e3,
    }


def pareto(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats in both coordinates (lower is better),
    sorted by the first coordinate."""
    keep = [
        i
        for i, (x, y) in enumerate(points)
        if not any((a <= x and b <= y) and (a < x or b < y) for a, b in points)
    ]
    return sorted(keep, key=lambda i: points[i])


def plot(results: dict, out: str | Path | None = None) -> Path:
    """(a) time against energy with the Pareto front; (b) energy against data per GU."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = out_dir(out) / f"{NAME}.png"
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.6))
    rows = [r for r in results["methods"] if math.isfinite(r["energy_kj_mean"])]
    for r in rows:
        ax.errorbar(r["energy_kj_mean"], r["mission_time_s_mean"], xerr=r["energy_kj_ci95"] or 0,
                    yerr=r["mission_time_s_ci95"] or 0, marker="o", capsize=3,
                    label=f"{r['method']} ({r['completion_rate']:.0%})")  # fmt: skip
    front = pareto([(r["energy_kj_mean"], r["mission_time_s_mean"]) for r in rows])
    front_x = [rows[i]["energy_kj_mean"] for i in front]
    front_y = [rows[i]["mission_time_s_mean"] for i in front]
    ax.plot(front_x, front_y, "k--", lw=0.8, label="Pareto front")
    n = rows[0]["cities_all_completed"] if rows else 0
    ax.set(xlabel="energy per mission [kJ]", ylabel="mission time [s]",
           title=f"Time against energy ({n} cities all completed)")  # fmt: skip
    ax.legend(fontsize=7)
    for method in dict.fromkeys(r["method"] for r in results["data"]):
        mine = [r for r in results["data"] if r["method"] == method]
        x = [r["data_mbit"] for r in mine]
        y = [(r["energy_j_mean"] or math.nan) / 1e3 for r in mine]
        e = [(r["energy_j_ci95"] or 0) / 1e3 for r in mine]
        bx.errorbar(x, y, yerr=e, marker="o", capsize=3, label=method)
    bx.set(xlabel="data volume per GU [Mbit]", ylabel="energy per mission [kJ]",
           title="Energy against data per GU (every mission)")  # fmt: skip
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
