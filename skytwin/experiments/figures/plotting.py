"""Shared drawing for the figure scripts: sweep panels and training curves.

matplotlib is imported here (and in the figure scripts), never in the library layers.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from skytwin.experiments.common import number, rolling  # noqa: E402

STYLE = {  # method -> colour, line style, marker, label
    "dt-td3": ("tab:red", "-", "o", "DT-assisted SATD3TD (dt-td3)"),
    "td3": ("tab:blue", "-", "s", "SATD3TD without DT (td3)"),
    "dt-ddpg": ("tab:orange", "--", "^", "DT-assisted SADDPG (dt-ddpg)"),
    "ddpg": ("tab:green", "--", "v", "SADDPG without DT (ddpg)"),
    "planner-oracle": ("0.2", ":", "*", "planner-oracle (knows the city)"),
    "planner-twin": ("tab:purple", ":", "D", "planner-twin (replans on the twin)"),
    "dt-td3-ego": ("tab:brown", "-.", "P", "dt-td3-ego (egocentric state, our change)"),
    "td3-ego": ("tab:cyan", "-.", "X", "td3-ego (egocentric state, our change)"),
    "dt-td3-ego-safe": ("tab:pink", "-", "P", "dt-td3-ego-safe (our change)"),
    "td3-ego-safe": ("tab:olive", "-", "X", "td3-ego-safe (our change)"),
    "dt-ddpg-ego-safe": ("goldenrod", "--", "<", "dt-ddpg-ego-safe (our change)"),
    "ddpg-ego-safe": ("teal", "--", ">", "ddpg-ego-safe (our change)"),
    "dt-td3-map-safe": ("darkred", "-", "h", "dt-td3-map-safe (paper's state, our change)"),
    "dt-td3-map-cone": ("crimson", "-", "h", "dt-td3-map-cone (paper's state, our change)"),
    "td3-map-cone": ("navy", "-", "H", "td3-map-cone (paper's state, our change)"),
    "dt-td3-map-narrow": ("firebrick", "-", "d", "dt-td3-map-narrow (paper's state, our change)"),
    "td3-map-narrow": ("royalblue", "-", "D", "td3-map-narrow (paper's state, our change)"),
    "dt-ddpg-map-narrow": ("darkorange", "--", "^", "dt-ddpg-map-narrow (paper's state, ours)"),
    "dt-td3-ego-mix": ("magenta", "-", "*", "dt-td3-ego-mix (mixed densities, our change)"),
    "scripted-map-narrow": ("black", (0, (1, 1)), "|", "scripted-map-narrow (fixed action)"),
    "scripted-map-safe": ("black", (0, (1, 1)), "|", "scripted-map-safe (fixed action)"),
    "scripted-map-cone": ("black", (0, (1, 1)), "|", "scripted-map-cone (fixed action)"),
    "scripted-ego-safe": ("0.45", (0, (1, 1)), "_", "scripted-ego-safe (fixed action)"),
}


LOG_X_EPISODES = 300
"""Training curves longer than this many episodes get a logarithmic episode axis."""


def style(method: str) -> dict:
    """Colour, line style, marker and label of ``method`` (grey for an unknown one).

    A one-change variant (``methods.ONE_CHANGES``) takes its colour from its change and
    its line from its shield (solid with the twin, dashed without).
    """
    color, ls, marker, label = STYLE.get(method) or _one_change_style(method)
    return {"color": color, "ls": ls, "marker": marker, "label": label}


def _one_change_style(method: str) -> tuple:
    from skytwin.methods import METHODS, ONE_CHANGES

    m = METHODS.get(method)
    if m is None or not m.one_change:
        return ("0.5", "-", ".", method)
    index = list(ONE_CHANGES).index(method.rsplit("-", 1)[1])
    return (f"C{index}", "-" if m.shield == "twin" else "--", "o", method)


def save(fig, path: str | Path) -> Path:
    """Save ``fig`` as PNG at ``path`` (folders created) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def _series(rows: Sequence[dict], knob: str, method: str, key: str) -> tuple:
    picked = sorted((number(str(r[knob])), r) for r in rows if r["method"] == method)
    x = np.array([p[0] for p in picked])
    y = np.array([number(_text(p[1].get(key))) for p in picked])
    ci = np.array([number(_text(p[1].get(key.replace("_mean", "_ci95")))) for p in picked])
    return x, y, ci


def _text(value) -> str | None:
    return None if value is None else str(value)


def _methods(rows: Sequence[dict]) -> list[str]:
    seen: list[str] = []
    for r in rows:
        if r["method"] not in seen:
            seen.append(r["method"])
    return seen


def plot_sweep(rows: Sequence[dict], knob: str, xlabel: str, path: str | Path, title: str) -> Path:
    """Three panels: mean mission time (failures at the limit) with 95% CI; completion
    rate; the mean over completed missions only, with its CI (a zoom on the methods that
    complete, which panel (a) squeezes against the limit).

    Args:
        rows: summary rows of :func:`experiments.common.run_sweep` (or read from its CSV).
        knob: the swept column (``data_mbit``, ``users``, ``obstacle_ratio``).
        xlabel: x-axis label.
        path: PNG path.
        title: figure title.
    """
    fig, (ax_t, ax_c, ax_d) = plt.subplots(1, 3, figsize=(16, 4.2), layout="constrained")
    methods = _methods(rows)
    span = np.ptp([number(str(r[knob])) for r in rows]) or 1.0
    for i, method in enumerate(methods):
        st = style(method)
        x, y, ci = _series(rows, knob, method, "mission_time_capped_s_mean")
        dodge = (i - (len(methods) - 1) / 2) * 0.01 * span  # keep equal points apart
        ax_t.errorbar(x + dodge, y, yerr=np.nan_to_num(ci), capsize=3, ms=5, **st)
        x, rate, _ = _series(rows, knob, method, "completion_rate")
        ax_c.plot(x, 100 * rate, ms=5, **st)
        x, y, ci = _series(rows, knob, method, "mission_time_s_mean")
        if np.isfinite(y).any():
            ax_d.errorbar(x + dodge, y, yerr=np.nan_to_num(ci), capsize=3, ms=5, **st)
    limit_s = max(number(_text(r.get("limit_s"))) for r in rows)
    if limit_s == limit_s:  # the episode limit, where every failed mission sits
        ax_t.axhline(limit_s, color="0.5", lw=0.8, ls="--")
        ax_t.set_ylim(0, 1.08 * limit_s)
    ax_t.set(xlabel=xlabel, ylabel="mission time [s] (failed = episode limit, dashed)")
    ax_t.set_title("(a) mean mission time, 95% CI", fontsize=10)
    ax_c.set(xlabel=xlabel, ylabel="missions completed [%]", ylim=(-3, 103))
    ax_c.set_title("(b) completion rate (all GUs served, no crash)", fontsize=10)
    ax_d.set(xlabel=xlabel, ylabel="mission time [s], completed missions")
    ax_d.set_title("(c) completed missions only, 95% CI", fontsize=10)
    for ax in (ax_t, ax_c, ax_d):
        ax.grid(alpha=0.3)
    ax_c.legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=11)
    return save(fig, path)


def plot_curves(ax, curves: dict[str, dict], key: str, window: int, ylabel: str) -> None:
    """Training curves: trailing mean over ``window`` episodes, band of half its std.

    Args:
        ax: matplotlib axes.
        curves: method -> {"episode": (N,), key: (N,)} arrays.
        key: the column to draw.
        window: sliding window [episodes] (the paper's 20).
        ylabel: y-axis label.

    A series that is never negative (served GUs, collisions) has its band cut at zero;
    runs longer than ``LOG_X_EPISODES`` episodes are drawn on a log episode axis.
    """
    longest = 0.0
    for method, data in curves.items():
        x = np.asarray(data["episode"], dtype=float)
        y = np.asarray(data[key], dtype=float)
        if y.size == 0 or not np.isfinite(y).any():
            continue
        mean, std = rolling(y, window)
        low = mean - std / 2
        if np.nanmin(y) >= 0:  # a count: the band stops at zero
            low = np.maximum(low, 0.0)
        st = style(method)
        ax.plot(x, mean, color=st["color"], ls=st["ls"], lw=1.4, label=st["label"])
        ax.fill_between(x, low, mean + std / 2, color=st["color"], alpha=0.2, lw=0)
        longest = max(longest, float(x.max()))
    xlabel = "training episode"
    if longest > LOG_X_EPISODES:  # the learning phase would be a sliver of a linear axis
        ax.set_xscale("log")
        xlabel += " (log scale)"
    ax.set(xlabel=xlabel, ylabel=ylabel)
    ax.grid(alpha=0.3)
