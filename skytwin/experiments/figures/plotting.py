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

LINE_BY_SHIELD = {"twin": "-", "snapshot": "--", "strict": "-."}
"""A learned method's line: solid with the twin (DT-assisted), dashed without."""
MARKER_BY_ALGO = {"td3": "o", "ddpg": "^", "ppo": "s"}
"""A learned method's marker: its algorithm."""
PAPER_NAMES = {"td3": "SATD3TD", "ddpg": "SADDPG"}
"""The paper's names of its two algorithms (the labels of its four methods)."""
PLANNER_MARKERS = ("*", "D", "P", "X", "h", "H")
"""The planners' markers, in registry order."""


LOG_X_EPISODES = 300
"""Training curves longer than this many episodes get a logarithmic episode axis."""


def style(method: str) -> dict:
    """Colour, line style, marker and label of ``method``, derived from its axes.

    A learned method's colour is its family's (every axis but the shield: a DT pair
    shares it), its line the shield's (:data:`LINE_BY_SHIELD`), its marker the
    algorithm's (:data:`MARKER_BY_ALGO`); scripted methods are black and dotted (the
    rules grey), planners grey and dotted, each with its own marker; an unknown name is
    grey.
    """
    from skytwin.methods import METHODS

    m = METHODS.get(method)
    if m is None:
        return {"color": "0.5", "ls": "-", "marker": ".", "label": method}
    if m.kind == "planner":
        planners = [n for n, x in METHODS.items() if x.kind == "planner"]
        marker = PLANNER_MARKERS[planners.index(method) % len(PLANNER_MARKERS)]
        return {"color": "0.25", "ls": ":", "marker": marker, "label": method}
    if m.kind == "scripted":
        rule = m.rule is not None
        return {"color": "0.45" if rule else "black", "ls": (0, (1, 1)),
                "marker": "_" if rule else "|", "label": method}  # fmt: skip
    colours = _palette()
    colour = colours[_families().index(_family(m)) % len(colours)]
    return {"color": colour, "ls": LINE_BY_SHIELD.get(m.shield, "-"),
            "marker": MARKER_BY_ALGO.get(m.algo, "."), "label": _label(m)}  # fmt: skip


def _palette() -> list:
    """27 distinct colours: tab10, then Dark2 and Set1 (one per learned family)."""
    return [c for name in ("tab10", "Dark2", "Set1") for c in matplotlib.colormaps[name].colors]


def _family(m) -> tuple:
    """A learned method's axes but its shield, name and words (a DT pair's common key)."""
    import dataclasses

    skip = {"name", "description", "tags", "shield"}
    return tuple(getattr(m, f.name) for f in dataclasses.fields(m) if f.name not in skip)


def _families() -> list[tuple]:
    """The learned families in registry order (the colour cycle follows it)."""
    from skytwin.methods import METHODS

    out: list[tuple] = []
    for m in METHODS.values():
        if m.learned and _family(m) not in out:
            out.append(_family(m))
    return out


def _label(m) -> str:
    """The paper's name for its four methods, the method's name for the others."""
    if not m.faithful:
        return m.name
    paper = PAPER_NAMES[m.algo]
    words = f"DT-assisted {paper}" if m.shield == "twin" else f"{paper} without DT"
    return f"{words} ({m.name})"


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
