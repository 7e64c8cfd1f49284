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

from experiments.common import Budget, out_dir
from skytwin.config import Config

FIGURES: dict[str, str] = {
    "sa_convergence": "experiments.fig_sa_convergence",
    "state": "experiments.fig_state",
    "trajectory": "experiments.fig_trajectory",
    "convergence": "experiments.fig_convergence",
    "served_collisions": "experiments.fig_served_collisions",
    "datasize": "experiments.fig_datasize",
    "users": "experiments.fig_users",
    "obstacles": "experiments.fig_obstacles",
}
FLIES_MISSIONS = ("state", "trajectory", "datasize", "users", "obstacles")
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


def module(name: str) -> ModuleType:
    """The experiment module of figure ``name``."""
    return importlib.import_module(FIGURES[canonical(name)])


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


REPRODUCE_POINTS = 5
"""Sweep points ``skytwin reproduce`` flies per sweep figure (its 30-minute budget)."""


def reproduce(
    names: list[str],
    out: str | Path | None,
    budget: Budget,
    retrain: bool = False,
    steps: int | None = None,
    echo=print,
) -> list[dict[str, Any]]:
    """Make every figure of ``names`` in turn (after retraining, with ``retrain``).

    Prints a line per figure as it finishes and keeps ``<out>/reproduce_log.csv``
    (figure, seconds, PNG, and the whole run's seconds) up to date.
    """
    from experiments.common import write_csv

    start = time.perf_counter()
    if retrain:
        from experiments.retrain import retrain_all

        budget = retrain_all(budget, steps, echo)
    made, log = [], []
    for name in names:
        made.append(make_figure(name, out=out, budget=budget))
        echo(f"{made[-1]['name']}: {made[-1]['seconds']:.0f} s")
        log.append({"figure": made[-1]["name"], "seconds": round(made[-1]["seconds"], 1)})
        log[-1]["png"] = Path(made[-1]["png"]).name
        log[-1]["total_s"] = round(time.perf_counter() - start, 1)
        write_csv(log, out_dir(out) / "reproduce_log.csv")
    return made
