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
):
    """Make every figure of ``names`` in turn (after retraining, with ``retrain``).

    Yields each :func:`make_figure` result as it finishes, and keeps
    ``<out>/reproduce_log.csv`` (figure, seconds, PNG) up to date.
    """
    from experiments.common import write_csv

    if retrain:
        budget = retrain_all(budget, steps, echo)
    log: list[dict] = []
    for name in names:
        made = make_figure(name, out=out, budget=budget)
        log.append(
            {"figure": made["name"], "seconds": round(made["seconds"], 1), "png": made["png"]}
        )
        write_csv(log, out_dir(out) / "reproduce_log.csv")
        yield made


def retrain_all(budget: Budget, steps: int | None, echo=print) -> Budget:
    """Train the four learned methods afresh; the budget then uses their policies and logs."""
    raise NotImplementedError("--retrain waits for skytwin.training")
