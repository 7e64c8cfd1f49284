"""Mission time of the main methods under each channel model, on one set of cities.

Each model of ``radio.model`` (the paper's free space + fixed excess and the three 3GPP
TR 36.777 aerial models, docs/design.md section 13; LoS from the geometry throughout)
flown by the same methods on the same held-out cities of the config: the recommended
learned method (``DEFAULT_MISSION_METHOD``), the safe glide, ``planner-free`` and the
reference ``planner-oracle``. Each bar: the mean mission time over the completed
missions with its 95 % t-interval; the completion rate is written above it. Where the
bars of a method differ, its ranking against the others may too: that is the question
(issue 40, item 5).

Budget: at most :data:`MAX_SCENARIOS` cities (``budget.scenarios`` fewer), the methods
of ``budget.methods`` if given. Writes ``fig_channels.png`` and ``fig_channels.csv`` (one
row per model and method, :func:`skytwin.experiments.common.summarize`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from skytwin.config import FORMULA_MODELS, Config
from skytwin.experiments.common import Budget, out_dir, run_sweep, write_csv
from skytwin.methods import DEFAULT_MISSION_METHOD

NAME = "fig_channels"
KNOB = "radio_model"
MAX_SCENARIOS = 10
DEFAULT_METHODS = (
    DEFAULT_MISSION_METHOD,
    "scripted-ego-glide-safe",
    "planner-free",
    "planner-oracle",
)


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly every method under every channel model; write the CSV rows."""
    budget = budget or Budget()
    methods = budget.methods or tuple(m for m in DEFAULT_METHODS if budget.policy_exists(m))
    flown = dataclasses.replace(
        budget, methods=methods, scenarios=min(budget.scenarios, MAX_SCENARIOS)
    )
    rows = run_sweep(cfg or Config(), KNOB, list(FORMULA_MODELS), flown)
    write_csv(rows, out_dir(out) / f"{NAME}.csv")
    return rows


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Grouped bars: mission time per channel model and method, completion above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    path = out_dir(out) / f"{NAME}.png"
    models = list(dict.fromkeys(r[KNOB] for r in results))
    methods = list(dict.fromkeys(r["method"] for r in results))
    by = {(r[KNOB], r["method"]): r for r in results}
    width = 0.8 / max(len(methods), 1)
    fig, ax = plt.subplots(figsize=(10, 4.5))
    x = np.arange(len(models))
    for j, method in enumerate(methods):
        rows = [by.get((m, method), {}) for m in models]
        y = [r.get("mission_time_s_mean") or np.nan for r in rows]
        e = [r.get("mission_time_s_ci95") or 0.0 for r in rows]
        bars = ax.bar(x + (j - (len(methods) - 1) / 2) * width, y, width, yerr=e, capsize=2,
                      label=method)  # fmt: skip
        for bar, r in zip(bars, rows, strict=True):
            if r:
                ax.annotate(f"{r['completion_rate']:.0%}", (bar.get_x() + bar.get_width() / 2,
                            bar.get_height()), ha="center", va="bottom", fontsize=7)  # fmt: skip
    ax.set_xticks(x, models)
    ax.set(ylabel="mission time [s] (completed missions)",
           title="Mission time under each channel model (same cities)")  # fmt: skip
    ax.legend(fontsize=8, loc="upper center", ncol=len(methods), bbox_to_anchor=(0.5, -0.08))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
