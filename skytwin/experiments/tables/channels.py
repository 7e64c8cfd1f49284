"""Do the rankings change under the ray-traced channel? One scene, two channels (issue 40).

Reads the committed evaluations of a scene under the project's model
(``results/evaluation/scenes/<scene>/<method>.json``) and under ``radio.model =
"raytraced"`` (``.../<scene>/raytraced/<method>.json``, flown on the first GU draws), and
sets each method's result on the same draws side by side: the share completed, the mean
mission time over the completed flights and the mean score (each world's reference time
over the method's, 0 for a failed flight: ``runstats.city_scores``), ranked by that
score; then the rank correlation of the two rankings (Spearman's rho, Kendall's tau;
``scipy.stats``). Nothing is flown here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skytwin.experiments.statistics.runstats import city_scores, scenario_key

REFERENCE = "planner-oracle"
TRACED = "raytraced"
"""The subfolder of a scene's evaluations flown with the ray-traced channel."""


def _rows(path: Path) -> list[dict] | None:
    return json.loads(path.read_text(encoding="utf-8"))["scenarios"] if path.is_file() else None


def _summary(rows: list[dict], reference: list[dict]) -> dict:
    ref = {scenario_key(r): r for r in reference}
    keys = [scenario_key(r) for r in rows]
    times = [r["mission_time_s"] if r["completed"] else None for r in rows]
    ref_s = [ref[k]["mission_time_s"] if ref[k]["completed"] else None for k in keys]
    done = [t for t in times if t is not None]
    return {
        "completed": float(np.mean([r["completed"] for r in rows])),
        "time_s": float(np.mean(done)) if done else float("nan"),
        "score": float(np.nanmean(city_scores(times, ref_s))),
    }


def compare(folder: Path) -> dict[str, dict]:
    """method -> {"model": summary, "traced": summary} over the draws flown traced."""
    traced_dir = folder / TRACED
    ref_model = _rows(folder / f"{REFERENCE}.json")
    ref_traced = _rows(traced_dir / f"{REFERENCE}.json")
    if ref_model is None or ref_traced is None:
        return {}
    out = {}
    for path in sorted(traced_dir.glob("*.json")):
        if path.stem == REFERENCE:
            continue  # the yardstick of both worlds' scores
        traced, model = _rows(path), _rows(folder / path.name)
        if not traced or model is None:
            continue
        keys = {scenario_key(r) for r in traced}
        model = [r for r in model if scenario_key(r) in keys]
        if len(model) != len(traced):
            continue  # the model's evaluation lacks some of the draws
        out[path.stem] = {
            "model": _summary(model, ref_model),
            "traced": _summary(traced, ref_traced),
        }
    return out


def _ranks(values: list[float]) -> list[int]:
    order = sorted(range(len(values)), key=lambda i: -values[i])
    ranks = [0] * len(values)
    for rank, i in enumerate(order, start=1):
        ranks[i] = rank
    return ranks


def lines(folder: Path) -> list[str]:
    """The side-by-side table as Markdown rows, then the rank correlations."""
    from scipy import stats

    found = compare(folder)
    out = ["| method | completed (model) | time [s] (model) | score (model) | rank (model) "
           "| completed (traced) | time [s] (traced) | score (traced) | rank (traced) |",
           "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    if len(found) < 2:
        return [*out, "| not flown with the ray-traced channel yet | | | | | | | | |"]
    names = list(found)
    rank_m = _ranks([found[n]["model"]["score"] for n in names])
    rank_t = _ranks([found[n]["traced"]["score"] for n in names])
    for i in sorted(range(len(names)), key=lambda i: rank_t[i]):
        m, t = found[names[i]]["model"], found[names[i]]["traced"]
        out.append(
            f"| `{names[i]}` | {m['completed']:.0%} | {m['time_s']:.1f} | {m['score']:.3f} | "
            f"{rank_m[i]} | {t['completed']:.0%} | {t['time_s']:.1f} | {t['score']:.3f} | "
            f"{rank_t[i]} |"
        )
    rho, tau = stats.spearmanr(rank_m, rank_t)[0], stats.kendalltau(rank_m, rank_t)[0]
    out += ["", f"Rank correlation over {len(names)} methods: Spearman's rho {rho:.2f}, "
            f"Kendall's tau {tau:.2f}."]  # fmt: skip
    return out
