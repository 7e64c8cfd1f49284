"""The hard-cities tables (issue 21): every method on a suite's held-out cities.

``skytwin hard [--suite regulated-heavy]`` prints :func:`tables`, from the committed
evaluations (``results/evaluation/<suite>/``; nothing is flown):

- the evaluation table (:func:`skytwin.experiments.tables.report.evaluation_table`);
- the paired comparisons of the issue's targets, city by city
  (:func:`skytwin.experiments.tables.report.paired`): the best DT-assisted learned method
  against its scripted yardstick, the best classical planner and the glide rules, and each
  DT-assisted method against its no-DT sibling;
- over training runs (``seeds/<method>.json``): the mean normalised score (the rank: a
  failed mission scores 0), its IQM with a bootstrap interval over runs (whole runs;
  ``--bootstrap stratified``: rliable's stratified bootstrap) and the probability of
  improvement for the DT pairs and the TD3 / DDPG pairs (:func:`run_stats`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skytwin.experiments.figures.fig_card import load_runs
from skytwin.experiments.tables.report import evaluation_table, paired
from skytwin.methods import METHODS, select, tagged
from skytwin.methods import paired as method_pairs

YARDSTICK = "scripted-ego-link"
RULES = tuple(tagged("baseline"))
"""The glide rules (``skytwin.planning.glide``): classical baselines that come down."""
HARD_STATES = ("ego-link", "ego-near", "ego-seen")
"""The states of the hard-suite learners (the ego state with link entries)."""
PLANNERS = select(kind="planner", without=("reference",))
"""The classical planners that know only what a UAV could (the best one is the hard
suites' planner yardstick)."""


def _link_pairs(axis: str, better: str, worse: str) -> tuple[tuple[str, str], ...]:
    """The registry's pairs on ``axis`` among the hard-suite methods (``HARD_STATES``)."""
    return tuple(
        (a, b) for a, b in method_pairs(axis, better, worse) if METHODS[a].state in HARD_STATES
    )


DT_PAIRS = _link_pairs("shield", "twin", "snapshot")
"""(DT-assisted, without DT) hard-suite methods: the twin's worth."""
ALGO_PAIRS = _link_pairs("algo", "td3", "ddpg")
"""(TD3, DDPG) hard-suite methods: the algorithm's worth."""


def _rows(folder: Path, method: str) -> list[dict] | None:
    path = folder / f"{method}.json"
    return json.loads(path.read_text())["scenarios"] if path.is_file() else None


def _best_planner(folder: Path) -> str | None:
    """The classical planner with the highest completion, then the shortest mean time."""
    found = []
    for m in PLANNERS:
        rows = _rows(folder, m)
        if rows:
            done = [r["mission_time_s"] for r in rows if r["completed"]]
            found.append((-len(done), float(np.mean(done)) if done else 1e9, m))
    return min(found)[2] if found else None


def paired_lines(folder: Path) -> list[str]:
    """Markdown rows: a vs b, both completed, only a, only b, time a - b with its CI."""
    out = ["| a vs b | both completed | only a | only b | time a - b [s] (95% CI) |",
           "|---|---|---|---|---|"]  # fmt: skip
    best = _best_planner(folder)
    pairs = [(a, YARDSTICK) for a, _ in DT_PAIRS] + [(a, best) for a, _ in DT_PAIRS if best]
    pairs += [(a, rule) for rule in RULES for a, _ in DT_PAIRS]
    pairs += list(DT_PAIRS) + list(ALGO_PAIRS)
    for a, b in pairs:
        ra, rb = _rows(folder, a), _rows(folder, b)
        if ra is None or rb is None:
            continue
        p = paired(ra, rb)
        diff = f"{p['diff_s_mean']:+.1f} ± {p['diff_s_ci95']:.1f}" if p["both"] > 1 else "-"
        out.append(f"| `{a}` vs `{b}` | {p['both']} | {p['a_only']} | {p['b_only']} | {diff} |")
    return out


def run_lines(folder: Path, bootstrap: str = "runs") -> list[str]:
    """Markdown rows over training runs (:func:`run_table`) of the suite in ``folder``:
    the DT pairs and the TD3 / DDPG pairs."""
    return run_table(load_runs(folder), DT_PAIRS + ALGO_PAIRS, bootstrap)


def run_stats(
    runs: dict[str, list[list[dict]]], pairs: tuple[tuple[str, str], ...], bootstrap: str = "runs"
) -> list[dict]:
    """The statistics over training runs of every method of ``runs`` (:func:`load_runs`;
    the oracle's one run gives the normalised score), best mean score first, then P(A > B)
    for each ``(A, B)`` of ``pairs`` that both have runs; [] without the oracle.

    Methods are ranked by the **mean** normalised score
    (:func:`skytwin.experiments.statistics.runstats.mean_score`, a failed mission scores 0), not by
    the IQM, which trims the lowest quarter of the scores and so can hide up to 25 % of
    failed missions. Cities are paired with the oracle's by scenario id
    (:func:`skytwin.experiments.statistics.runstats.score_matrix`; ValueError where the ids differ).
    ``bootstrap`` picks the intervals' resampling (``runstats.BOOTSTRAPS``: whole runs,
    or rliable's stratified bootstrap).

    A method's row: ``kind="method"``, ``name``, ``runs``, ``mean`` (the rank), ``value``
    (the IQM), ``low``, ``high`` (NaN with one run), ``completed`` and ``crash_free`` (each
    run's share, min and max). A pair's row: ``kind="pair"``, ``a``, ``b``, ``runs`` (of
    each), ``value`` (P), ``low``, ``high`` (NaN when both have one run: a fixed rule has
    one run, and the interval then resamples the other side's).
    """
    from skytwin.experiments.figures.fig_card import ORACLE
    from skytwin.experiments.statistics.runstats import (
        improvement_probability,
        iqm_interval,
        mean_score,
        score_matrix,
    )

    if ORACLE not in runs:
        return []

    def matrix(method: str) -> np.ndarray:
        return score_matrix(runs[method], runs[ORACLE][0], method)

    def rng() -> np.random.Generator:  # one stream per row: a row does not move with others
        return np.random.default_rng(0)

    def shares(method: str, done) -> tuple[float, float]:  # each run's share, min and max
        v = [np.mean([done(r) for r in run]) for run in runs[method]]
        return float(min(v)), float(max(v))

    out = []
    for m in runs:
        if m == ORACLE:
            continue
        scores = matrix(m)
        s = iqm_interval(scores, rng(), bootstrap)
        out.append({"kind": "method", "name": m, "runs": s["runs"], "mean": mean_score(scores),
                    "value": s["iqm"], "low": s["low"], "high": s["high"],
                    "completed": shares(m, lambda r: r["completed"]),
                    "crash_free": shares(m, lambda r: r["crashes"] == 0)})  # fmt: skip
    out.sort(key=lambda row: -row["mean"])
    for a, b in pairs:
        if a in runs and b in runs:
            ma, mb = matrix(a), matrix(b)
            p = improvement_probability(ma, mb, rng(), bootstrap)
            one = max(len(ma), len(mb)) == 1
            out.append({"kind": "pair", "a": a, "b": b, "runs": (len(ma), len(mb)),
                        "value": p["p"], "low": float("nan") if one else p["low"],
                        "high": float("nan") if one else p["high"]})  # fmt: skip
    return out


def share_span(v: tuple[float, float]) -> str:
    """The runs' share, min and max, as ``93%`` (equal) or ``88% .. 94%``."""
    return f"{v[0]:.0%}" if v[0] == v[1] else f"{v[0]:.0%} .. {v[1]:.0%}"


def run_table(
    runs: dict[str, list[list[dict]]], pairs: tuple[tuple[str, str], ...], bootstrap: str = "runs"
) -> list[str]:
    """:func:`run_stats` as Markdown rows: the mean score (the rank), the IQM score
    [interval], the range of the runs' completed and crash-free shares, then P(A > B)
    [interval] in the IQM's columns."""
    rows = run_stats(runs, pairs, bootstrap)
    if not rows:
        return []

    def interval(row: dict) -> str:
        return "-" if np.isnan(row["low"]) else f"{row['low']:.3f} .. {row['high']:.3f}"

    out = ["| method | runs | mean score (0 failed; the rank) "
           "| IQM score (oracle time / time, 0 failed) | 95% interval over runs "
           "| completed (runs) | crash-free (runs) |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        if r["kind"] == "method":
            out.append(f"| `{r['name']}` | {r['runs']} | {r['mean']:.3f} | {r['value']:.3f} | "
                       f"{interval(r)} | {share_span(r['completed'])} | "
                       f"{share_span(r['crash_free'])} |")  # fmt: skip
        else:
            out.append(f"| P(`{r['a']}` > `{r['b']}`) | {r['runs'][0]} / {r['runs'][1]} | | "
                       f"{r['value']:.3f} | {interval(r)} | | |")  # fmt: skip
    return out


def noise_lines(folder: Path) -> list[str]:
    """The exploration-noise ablation: the same recipe with sigma 0.1 (``ablation/``)
    against the shipped sigma 0.3, on the same cities."""
    out = ["| method | exploration noise | completion | time [s] (completed) | "
           "vs sigma 0.3: time diff [s] (95% CI; n) |", "|---|---|---|---|---|"]  # fmt: skip
    for a, b in DT_PAIRS:
        for m in (a, b):
            shipped, low = _rows(folder, m), _rows(folder / "ablation", f"{m}-noise0.1")
            if shipped is None or low is None:
                continue
            for sigma, rows in (("0.3 (shipped)", shipped), ("0.1", low)):
                done = [r["mission_time_s"] for r in rows if r["completed"]]
                t = f"{np.mean(done):.1f}" if done else "-"
                vs = "-"
                if rows is low:
                    p = paired(low, shipped)
                    vs = f"{p['diff_s_mean']:+.1f} ± {p['diff_s_ci95']:.1f} ({p['both']})"
                out.append(f"| `{m}` | {sigma} | {len(done) / len(rows):.0%} | {t} | {vs} |")
    return out


def tables(folder: Path, bootstrap: str = "runs") -> str:
    """The suite's tables as Markdown, a blank line apart (what ``skytwin hard`` prints):
    the evaluation table, :func:`paired_lines`, :func:`run_lines` (``bootstrap``: the
    intervals over runs, ``runstats.BOOTSTRAPS``) and :func:`noise_lines`."""
    parts = [evaluation_table(folder), "\n".join(paired_lines(folder))]
    parts += ["\n".join(run_lines(folder, bootstrap)), "\n".join(noise_lines(folder))]
    return "\n\n".join(parts) + "\n"
