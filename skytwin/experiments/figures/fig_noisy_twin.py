"""What the twin is worth when the echoes are noisy: twin against snapshot over P_D, P_FA.

With ``sensing.model = "isac"`` (``skytwin.twin.occupancy``) every slot's echo misses
buildings with probability 1 - P_D and raises false alarms with probability P_FA. The
DT-assisted method reads the occupancy twin fused over the mission; its "without DT"
sibling reads only the current slot's detections (``snapshot``). For each (P_D, P_FA)
of the grid both fly the same held-out cities of the config (``skytwin figure
noisy_twin --suite regulated-heavy`` for the hard suite), and the figure shows
crash-free share, completion, spurious vetoes (moves cancelled for an obstacle that is
not there) and mission time against P_D, a line per P_FA and mode, and the map's
precision and recall slot by slot for the default profile.

Methods: ``--methods DT,NO_DT``, else the pair of :data:`PAIRS` whose policies are
shipped (the learned ``ego-link`` pair first), else the fixed rule in both modes.
Budget: at most :data:`MAX_SCENARIOS` cities a point. Writes ``fig_noisy_twin.csv`` (one
row per point and mode), ``fig_noisy_twin_slots.csv`` (the map quality per slot) and
``fig_noisy_twin.png``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import Budget, mean_ci, out_dir, write_csv

NAME = "fig_noisy_twin"
DETECTION = (0.8, 0.9, 0.95, 0.99)
FALSE_ALARM = (0.01, 0.03, 0.05)
MAX_SCENARIOS = 20
PAIRS = (("dt-td3-ego-link", "td3-ego-link"), ("scripted-ego-link", "scripted-ego-link"))
"""(DT-assisted, without DT) pairs; a scripted pair flies the fixed rule in both modes."""
SLOT_CITIES = 5
"""Cities whose map quality is followed slot by slot (default profile, twin)."""


def _pair(budget: Budget) -> tuple[str, str]:
    """``budget.methods`` (first: DT-assisted, last: without DT), else the first shipped pair."""
    if budget.methods:
        return budget.methods[0], budget.methods[-1]
    for dt, no_dt in PAIRS:
        if budget.policy_exists(dt) and budget.policy_exists(no_dt):
            return dt, no_dt
    return PAIRS[-1]


def _noisy(cfg: Config, p_d: float, p_fa: float) -> Config:
    return cfg.override(
        {
            "sensing.model": "isac",
            "sensing.detection_probability": p_d,
            "sensing.false_alarm_probability": p_fa,
        }
    )


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly the pair at every (P_D, P_FA); the map quality per slot; write both CSVs."""
    from skytwin.evaluate import evaluate
    from skytwin.methods import get_method, with_shield

    cfg, budget = cfg or Config(), budget or Budget()
    scenarios = range(min(budget.scenarios, MAX_SCENARIOS))
    dt, no_dt = _pair(budget)
    modes = {"twin": with_shield(get_method(dt), "twin")}
    modes["snapshot"] = with_shield(get_method(no_dt), "snapshot")
    rows = []
    for p_d in DETECTION:
        for p_fa in FALSE_ALARM:
            point = _noisy(cfg, p_d, p_fa)
            for mode, method in modes.items():
                policy = budget.policies.get(method.name)
                res = evaluate(method, point, scenarios, policy, budget.workers, False)
                rows.append(_row(p_d, p_fa, mode, method.name, res["scenarios"]))
    write_csv(rows, out_dir(out) / f"{NAME}.csv")
    slots = _slot_quality(cfg, modes["twin"], budget)
    write_csv(slots, out_dir(out) / f"{NAME}_slots.csv")
    return {"points": rows, "slots": slots}


def _row(p_d: float, p_fa: float, mode: str, method: str, rows: list[dict]) -> dict:
    times = [r["mission_time_s"] for r in rows if r.get("completed")]
    mean_t, half_t, _ = mean_ci(times)
    crash_free = [float(r["crashes"] == 0) for r in rows]
    return {
        "detection_probability": p_d,
        "false_alarm_probability": p_fa,
        "mode": mode,
        "method": method,
        "missions": len(rows),
        "completion_rate": float(np.mean([bool(r.get("completed")) for r in rows])),
        "crash_free_rate": float(np.mean(crash_free)),
        "mission_time_s_mean": mean_t,
        "mission_time_s_ci95": half_t,
        "spurious_vetoes_mean": float(np.mean([r["spurious_vetoes"] for r in rows])),
        "map_precision_mean": float(np.mean([r["map_precision"] for r in rows])),
        "map_recall_mean": float(np.mean([r["map_recall"] for r in rows])),
    }


def _slot_quality(cfg: Config, method, budget: Budget) -> list[dict]:
    """Precision and recall of the twin after every slot, over a few cities (default)."""
    from skytwin.agents.policies import load_policy
    from skytwin.env.factory import make_env
    from skytwin.evaluate import heldout_seed
    from skytwin.rollout import fly
    from skytwin.twin.occupancy import map_quality
    from skytwin.world.city import scene_from_seed

    noisy = cfg.override({"sensing.model": "isac"})
    env = make_env(method, noisy)
    policy = load_policy(method, noisy, budget.policies.get(method.name))
    out = []
    for i in range(min(SLOT_CITIES, budget.scenarios)):
        trace: list[tuple[float, float]] = []

        def record(e, trace=trace):
            sim = e.unwrapped.sim
            trace.append(map_quality(sim.twin, sim.true_height_m))

        fly(env, policy, scene_from_seed(noisy, heldout_seed(noisy, i)), seed=i, on_step=record)
        out += [
            {"city": i, "slot": t, "precision": p, "recall": r} for t, (p, r) in enumerate(trace)
        ]
    return out


def plot(results: dict, out: str | Path | None = None) -> Path:
    """Four panels against P_D (a line per P_FA and mode) and the map quality per slot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = results["points"]
    fig, axes = plt.subplots(1, 5, figsize=(22, 4.2))
    panels = (
        ("crash_free_rate", "crash-free share"),
        ("completion_rate", "completion"),
        ("spurious_vetoes_mean", "spurious vetoes per mission"),
        ("mission_time_s_mean", "mission time [s] (completed)"),
    )
    for ax, (key, label) in zip(axes, panels, strict=False):
        for p_fa in FALSE_ALARM:
            for mode, style in (("twin", "-"), ("snapshot", "--")):
                pts = [
                    r for r in rows if r["false_alarm_probability"] == p_fa and r["mode"] == mode
                ]
                ys = [r[key] if r[key] is not None else math.nan for r in pts]
                ax.plot([r["detection_probability"] for r in pts], ys, style, marker="o",
                        label=f"{mode}, P_FA {p_fa}")  # fmt: skip
        ax.set_xlabel("detection probability P_D")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    _plot_slots(axes[4], results["slots"])
    method = rows[0]["method"] if rows else ""
    fig.suptitle(f"noisy ISAC echoes: the occupancy twin ({method}) against the snapshot")
    fig.tight_layout()
    path = out_dir(out) / f"{NAME}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_slots(ax, slots: list[dict]) -> None:
    """Mean precision and recall over the followed cities at each slot."""
    if not slots:
        return
    last = max(r["slot"] for r in slots)
    for key in ("precision", "recall"):
        ys = [np.mean([r[key] for r in slots if r["slot"] == t]) for t in range(last + 1)]
        ax.plot(range(last + 1), ys, label=key)
    ax.set_xlabel("slot")
    ax.set_ylabel("occupied cells, looked at twice or more")
    ax.set_ylim(0.8, 1.005)
    ax.set_title("twin map quality (default profile)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
