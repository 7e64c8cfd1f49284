"""Figure name -> experiment module, and the one call that makes a figure.

Every module has ``run(cfg, out[, budget]) -> results`` (computes, writes the CSV) and
``plot(results, out)`` (writes the PNG). Names are the paper's figures in the order of
its section V; ``fig_`` prefixes are optional on the command line.
"""

from __future__ import annotations

import importlib
import inspect
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from skytwin.config import Config
from skytwin.experiments.common import Budget, MissingDataError, out_dir
from skytwin.experiments.figures.fig_sweeps import SWEEPS

FIGURES: dict[str, str] = {
    "sa_convergence": "skytwin.experiments.figures.fig_sa_convergence",
    "state": "skytwin.experiments.figures.fig_state",
    "trajectory": "skytwin.experiments.figures.fig_trajectory",
    "convergence": "skytwin.experiments.figures.fig_convergence",
    "served_collisions": "skytwin.experiments.figures.fig_served_collisions",
    "trial": "skytwin.experiments.figures.fig_trial",  # Figs. 5 and 6 over the fair trial's runs
    "datasize": "skytwin.experiments.figures.fig_sweeps",
    "room": "skytwin.experiments.figures.fig_room",
    "card": "skytwin.experiments.figures.fig_card",
    # beyond the paper: its claims over training runs
    "runs": "skytwin.experiments.figures.fig_runs",
    "users": "skytwin.experiments.figures.fig_sweeps",
    "obstacles": "skytwin.experiments.figures.fig_sweeps",
    "fleet": "skytwin.experiments.figures.fig_fleet",  # beyond the paper
    "noisy_twin": "skytwin.experiments.figures.fig_noisy_twin",  # beyond the paper: noisy echoes
    "channels": "skytwin.experiments.figures.fig_channels",  # beyond the paper: 3GPP channels
    "energy": "skytwin.experiments.figures.fig_energy",  # beyond the paper: joules
    "race": "skytwin.experiments.figures.fig_race",  # beyond the paper: learners per minute
}
FLIES_MISSIONS = (
    "state", "trajectory", "datasize", "users", "obstacles", "fleet", "noisy_twin", "channels",
    "energy",
)  # fmt: skip
"""Figures that fly policies (and so need the trained models)."""


def canonical(name: str) -> str:
    """``"fig_users"`` or ``"users"`` -> ``"users"``.

    Raises:
        KeyError: an unknown figure; the message lists the known ones.
    """
    key = name.removeprefix("fig_").replace("-", "_")
    if key not in FIGURES:
        raise KeyError(f"unknown figure {name!r}; known: {', '.join(FIGURES)}")
    return key


def module(name: str) -> ModuleType | Any:
    """What makes figure ``name``: its module, or for a sweep its :class:`Sweep`.

    Either has ``run(cfg, out[, budget])`` and ``plot(results, out)``.
    """
    key = canonical(name)
    if key in SWEEPS:
        return SWEEPS[key]
    return importlib.import_module(FIGURES[key])


def make_figure(
    name: str,
    cfg: Config | None = None,
    out: str | Path | None = None,
    budget: Budget | None = None,
) -> dict[str, Any]:
    """Run and plot one figure; returns its results, the PNG path and the wall time [s]."""
    mod = module(name)
    out = out_dir(out)
    start = time.perf_counter()
    kwargs = {"budget": budget} if "budget" in inspect.signature(mod.run).parameters else {}
    results = mod.run(cfg or Config(), out, **kwargs)
    png = mod.plot(results, out)
    return {
        "name": canonical(name),
        "results": results,
        "png": png,
        "seconds": time.perf_counter() - start,
    }


REPRODUCE_MINUTES = 25.0
"""Wall time ``skytwin reproduce`` plans for (the requirement is under 30 minutes)."""
POINTS_RANGE = (2, 5)


def distinct_points(cfg: Config, sweeps: list[str], points: int) -> int:
    """How many different scenarios the ``sweeps`` fly with ``points`` points each."""
    import json

    from skytwin.config import to_dict
    from skytwin.experiments.common import grid_points, point_config

    seen = set()
    for name in sweeps:
        sweep = SWEEPS[canonical(name)]
        for value in grid_points(sweep.values, points, sweep.anchor):
            seen.add(json.dumps(to_dict(point_config(cfg, sweep.knob, value)), sort_keys=True))
    return len(seen)


def plan_points(cfg: Config, budget: Budget, seconds_left: float, sweeps: list[str]) -> dict:
    """How many points each sweep can fly in ``seconds_left``, from a measured probe.

    The probe flies the first chunk of scenarios of every method on the paper's default
    scenario (10 GUs, 8 buildings, 10 Mbit), which the data-size and GU sweeps reuse
    when their grid holds it, and measures each method's cost per mission. A scenario
    point is taken to cost 1.2 x (the methods' summed cost per mission) x scenarios /
    workers (20 GUs or dense cities fly longer); the points are the most in
    ``POINTS_RANGE`` whose distinct scenarios fit. If even the fewest do not fit, the
    variants beyond the paper are left out of the sweeps first.

    Returns:
        ``{"points", "methods", "probe_s", "point_s", "scenario_points", "mission_s"}``.
    """
    import os

    from skytwin.experiments.common import SWEEP_METHODS, run_sweep, sweep_methods, with_budget

    probe = with_budget(budget, scenarios=min(budget.chunk, budget.scenarios))
    start = time.perf_counter()
    rows = run_sweep(cfg, "data_mbit", [cfg.mission.data_mbit], probe)
    probe_s = time.perf_counter() - start
    mission_s = {r["method"]: r["fly_s_mean"] for r in rows}
    mission_s = {m: (s if s == s else 0.0) for m, s in mission_s.items()}  # nan: all errors
    workers = budget.workers or os.cpu_count() or 1
    methods = sweep_methods(budget)
    low, high = POINTS_RANGE
    for keep in (methods, tuple(m for m in methods if m in SWEEP_METHODS)):
        point_s = 1.2 * sum(mission_s[m] for m in keep) * budget.scenarios / workers
        for points in range(high, low - 1, -1):
            n = distinct_points(cfg, sweeps, points)
            if n * point_s <= seconds_left - probe_s:
                return _plan(points, keep, probe_s, point_s, n, mission_s)
    return _plan(low, keep, probe_s, point_s, distinct_points(cfg, sweeps, low), mission_s)


def _plan(points, methods, probe_s, point_s, n, mission_s) -> dict:
    return {"points": points, "methods": methods, "probe_s": probe_s, "point_s": point_s} | {
        "scenario_points": n,
        "mission_s": mission_s,
    }


def reproduce(
    names: list[str],
    out: str | Path | None,
    budget: Budget,
    retrain: bool = False,
    steps: int | None = None,
    echo=print,
    cfg: Config | None = None,
    minutes: float = REPRODUCE_MINUTES,
) -> list[dict[str, Any]]:
    """Make every figure of ``names`` in turn (after retraining, with ``retrain``).

    With ``budget.points`` None the sweeps get as many points as fit the rest of
    ``minutes`` (:func:`plan_points`). Prints a line per figure and keeps
    ``<out>/reproduce_log.csv`` (figure, seconds, points, PNG, the run's seconds so far)
    up to date. A figure whose input data is absent (:class:`MissingDataError`: the
    committed evaluations or logs, which a wheel install lacks) is skipped with its
    reason, printed, logged and returned as ``{"name", "skipped"}``; the rest are drawn.
    """
    from skytwin.experiments.common import with_budget, write_csv

    cfg = cfg or Config()
    if retrain:
        from skytwin.experiments.retrain import retrain_all

        budget = retrain_all(budget, steps, echo)
    start = time.perf_counter()
    made, log = [], []
    for name in sorted(names, key=lambda n: n in SWEEPS):  # sweeps last, planned
        if name in SWEEPS and budget.points is None:
            left = minutes * 60 - (time.perf_counter() - start)
            plan = plan_points(cfg, budget, left, [n for n in names if n in SWEEPS])
            echo(
                f"sweeps: {plan['points']} points each, {plan['scenario_points']} scenarios "
                f"(a point ~{plan['point_s']:.0f} s, {left:.0f} s left)"
            )
            budget = with_budget(budget, points=plan["points"], methods=plan["methods"])
            costs = " ".join(f"{m}={c:.2f}" for m, c in plan["mission_s"].items())
            log.append({"figure": "plan", "seconds": round(plan["probe_s"], 1)})
            log[-1] |= {"points": plan["points"], "note": f"probe, s per mission: {costs}"}
        try:
            made.append(make_figure(name, cfg, out=out, budget=budget))
        except MissingDataError as err:
            made.append({"name": name, "skipped": str(err)})
            echo(f"{name}: skipped, {err}")
            log.append({"figure": name, "note": f"skipped: {err}"})
            write_csv(log, out_dir(out) / "reproduce_log.csv")
            continue
        echo(f"{made[-1]['name']}: {made[-1]['seconds']:.0f} s")
        points = budget.points if name in SWEEPS else ""
        log.append({"figure": name, "seconds": round(made[-1]["seconds"], 1), "points": points})
        log[-1] |= {
            "png": Path(made[-1]["png"]).name,
            "total_s": round(time.perf_counter() - start, 1),
        }
        write_csv(log, out_dir(out) / "reproduce_log.csv")
    return made
