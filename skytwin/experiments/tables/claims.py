"""The paper's three claims decided over training runs (issue 35, item 5).

The paper claims that its DT-assisted TD3 converges faster, flies more safely and
finishes missions sooner than TD3 without the twin and DDPG with and without it. Each
claim is an ordering of two methods that differ in one axis (DT against no DT, TD3
against DDPG), decided here over every shipped training run of both:

- **convergence**: per run, the first training step at which the validation score (GUs
  served at validation, ``results/train/<m>/seed-<s>_eval.csv``) reaches 95 % of its
  final value; A converges faster than B with probability P(step_A < step_B) over the
  pairs of runs (ties count half). A run whose final score is 0 learned nothing: it has
  no such step, and a pair where either side has none is untestable;
- **safety**: crashed missions on the held-out cities (P(A crashes on a city where B does
  not) turned into P(A safer), city by city over the pairs of runs) and collisions per
  training episode (averted plus crashes, the mean over a run's episodes; P over pairs
  of runs);
- **mission time**: P(A > B) on the normalised scores (the reference's time over the
  method's, 0 for a failed mission: :mod:`skytwin.experiments.statistics.runstats`), with its 95 %
  bootstrap interval resampling whole runs.

A claim **holds** where the interval lies above 0.5 (for the run-level measures,
convergence and collisions, which have no interval: where every pair of runs agrees), is
**reversed** where it lies below (every pair disagrees), is **not shown** otherwise;
with one run of either side there is no interval over runs (its P is given, the verdict
is "one run"); where both sides complete
no mission the mission-time claim is **untestable** and the row says at what budget
(updates per run, from the records ``models/<m>/seed-<s>.json``).

The runs are the evaluation files with one entry per shipped run (``skytwin evaluate
--runs all``): for the faithful four and the one-change pairs
``results/evaluation/trial/<m>.json`` on the paper's cities and
``results/evaluation/regulated-heavy/trial/<m>.json`` on ``regulated-heavy``; for each
suite's best recipe (:data:`RECIPES`) its seed study (``study/seeds``,
``regulated-heavy/seeds``); each against ``planner-oracle`` of its suite.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from skytwin.experiments.common import LEARNED_METHODS
from skytwin.experiments.statistics import runstats
from skytwin.methods import METHODS, MODELS_DIR
from skytwin.paths import results_dir

SUITES = {"paper": Path("."), "regulated-heavy": Path("regulated-heavy")}
"""Suite -> its folder under ``results/evaluation`` (its ``planner-oracle.json``)."""
RECIPES = {"paper": "map-narrow", "regulated-heavy": "ego-res"}
"""Suite -> the family suffix of its best learned recipe over runs (docs/results.md ranks
them: the narrow map-state four of the study on the paper's cities, the residual
learners on ``regulated-heavy``), whose runs are in ``<suite>/seeds`` or ``study/seeds``."""
CONVERGED = 0.95
"""A run has converged at the first validation that reaches this share of its final."""


def claim_pairs(methods: tuple[str, ...] = LEARNED_METHODS) -> list[tuple[str, str, str]]:
    """(claim axis, better, worse): the pairs of ``methods`` differing in one paper axis."""
    out = []
    for a in methods:
        for b in methods:
            ma, mb = METHODS[a], METHODS[b]
            if ma.shield == "twin" and mb.shield == "snapshot" and ma.algo == mb.algo:
                out.append(("DT > no DT", a, b))
            if ma.algo == "td3" and mb.algo == "ddpg" and ma.shield == mb.shield:
                out.append(("TD3 > DDPG", a, b))
    return out


def _csv(path: Path) -> list[dict]:
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _num(text: str | None) -> float:
    return float(text) if text not in (None, "") else float("nan")


def converged_step(train: list[dict], evals: list[dict]) -> int | None:
    """The training step of the first validation at 95 % of the final score (None: 0 final)."""
    if not evals:
        return None
    served = [_num(r["served_mean"]) for r in evals]
    final = served[-1]
    if not final > 0:
        return None
    step_of = {int(r["episode"]): int(float(r["step"])) for r in train}
    first = next(r for r, s in zip(evals, served, strict=True) if s >= CONVERGED * final)
    return step_of.get(int(first["episode"]))


def collisions_per_episode(train: list[dict]) -> float:
    """Averted moves plus crashes per training episode, the mean over the run's episodes."""
    return float(np.mean([_num(r["averted_collisions"]) + _num(r["crashes"]) for r in train]))


def _p_pairs(a: list[float | None], b: list[float | None], lower_is_better: bool) -> float | None:
    """P(A better than B) over the pairs of runs with a value on both sides (ties half)."""
    pairs = [(x, y) for x in a for y in b if x is not None and y is not None]
    if not pairs:
        return None
    sign = -1.0 if lower_is_better else 1.0
    return float(np.mean([(sign * (x - y) > 0) + 0.5 * (x == y) for x, y in pairs]))


def load_runs(folder: Path, method: str) -> dict[str, list[dict]] | None:
    """Seed -> scenario rows of ``method``'s per-run evaluation in ``folder`` (None: none)."""
    path = folder / f"{method}.json"
    if not path.is_file():
        return None
    runs = json.loads(path.read_text(encoding="utf-8")).get("runs") or {}
    return {seed: run["scenarios"] for seed, run in runs.items()}


def run_logs(method: str, seeds: list[str], train_dir: Path) -> list[tuple[list, list]]:
    """(episode log, validation log) of each run that has them."""
    out = []
    for s in seeds:
        train, evals = (
            train_dir / method / f"seed-{s}.csv",
            train_dir / method / f"seed-{s}_eval.csv",
        )
        if train.is_file() and evals.is_file():
            out.append((_csv(train), _csv(evals)))
    return out


def updates(method: str, seeds: list[str], models: Path = MODELS_DIR) -> list[int]:
    """Gradient updates of each shipped run (its record ``models/<m>/seed-<s>.json``)."""
    out = []
    for s in seeds:
        path = models / method / f"seed-{s}.json"
        if path.is_file():
            out.append(int(json.loads(path.read_text(encoding="utf-8")).get("updates") or 0))
    return out


def decide(
    a: str,
    b: str,
    folder: Path,
    train_dir: Path,
    rng: np.random.Generator,
    oracle_path: Path | None = None,
) -> dict | None:
    """Every claim of A over B on the runs in ``folder`` (None: a side has no runs there).

    ``oracle_path``: the reference's evaluation (default: ``folder``'s parent's).
    """
    runs_a, runs_b = load_runs(folder, a), load_runs(folder, b)
    oracle_path = oracle_path or folder.parent / "planner-oracle.json"
    if not runs_a or not runs_b or not oracle_path.is_file():
        return None
    oracle = json.loads(oracle_path.read_text(encoding="utf-8"))["scenarios"]
    score_a = runstats.score_matrix(list(runs_a.values()), oracle, a)
    score_b = runstats.score_matrix(list(runs_b.values()), oracle, b)
    ids = [runstats.scenario_key(r) for r in oracle]
    logs_a, logs_b = run_logs(a, list(runs_a), train_dir), run_logs(b, list(runs_b), train_dir)
    return {
        "runs": (len(runs_a), len(runs_b)),
        "updates": (updates(a, list(runs_a)), updates(b, list(runs_b))),
        "completed": (_completed(runs_a), _completed(runs_b)),
        "crashed": (_crashed(runs_a), _crashed(runs_b)),
        "convergence": _p_pairs(
            [converged_step(*log) for log in logs_a], [converged_step(*log) for log in logs_b], True
        ),
        "collisions": _p_pairs(
            [collisions_per_episode(t) for t, _ in logs_a],
            [collisions_per_episode(t) for t, _ in logs_b],
            True,
        ),
        "safety": runstats.improvement_probability(
            crash_free(runs_a, ids), crash_free(runs_b, ids), rng
        ),
        "time": runstats.improvement_probability(score_a, score_b, rng),
    }


def crash_free(runs: dict[str, list[dict]], ids: list) -> np.ndarray:
    """(runs, cities) 1 where the run's mission on the city did not crash, else 0."""
    out = []
    for rows in runs.values():
        by_id = {runstats.scenario_key(r): r for r in rows}
        out.append([0.0 if by_id[i].get("crashes") else 1.0 for i in ids])
    return np.array(out)


def _completed(runs: dict[str, list[dict]]) -> float:
    return float(np.mean([bool(r["completed"]) for rows in runs.values() for r in rows]))


def _crashed(runs: dict[str, list[dict]]) -> int:
    return sum(bool(r.get("crashes")) for rows in runs.values() for r in rows)


def verdict(p: dict | float | None, runs: tuple[int, int]) -> str:
    """holds / reversed / not shown from an interval; 'one run' without one; '-' without P."""
    if p is None:
        return "untestable"
    if min(runs) < 2:
        return "one run"
    if isinstance(p, float):
        return "holds" if p == 1.0 else "reversed" if p == 0.0 else "not shown"
    return "holds" if p["low"] > 0.5 else "reversed" if p["high"] < 0.5 else "not shown"


def _p(p: dict | float | None) -> str:
    if p is None:
        return "-"
    if isinstance(p, float):
        return f"{p:.2f}"
    if p["low"] == p["high"]:
        return f"{p['p']:.2f}"
    return f"{p['p']:.2f} ({p['low']:.2f}-{p['high']:.2f})"


def table(root: Path | None = None, train_dir: Path | None = None, seed: int = 0) -> str:
    """The claims table (Markdown) over every suite's runs (module docstring)."""
    root = root or results_dir() / "evaluation"
    train_dir = train_dir or results_dir() / "train"
    rng = np.random.default_rng(seed)
    lines = [
        "| suite | claim | A vs B | runs | updates a run | completed | crashed missions "
        "| converges sooner | fewer collisions / episode | crash-free | mission time |",
        "|---" * 11 + "|",
    ]
    for suite, _folder, runs, methods in sources():
        oracle = root / SUITES[suite] / "planner-oracle.json"
        for claim, a, b in claim_pairs(methods):
            got = decide(a, b, root / runs, train_dir, rng, oracle)
            if got is not None:
                lines.append(_row(suite, claim, a, b, got))
    return "\n".join(lines) if len(lines) > 2 else "No per-run evaluations yet."


def sources() -> list[tuple[str, Path, Path, tuple[str, ...]]]:
    """(suite, its folder, the runs folder, the methods compared): the faithful four, each
    one-change pair (:data:`skytwin.methods.ONE_CHANGES`) and the suite's best recipe."""
    from skytwin.methods import ONE_CHANGES

    out = []
    for suite, folder in SUITES.items():
        trial = folder / "trial"
        out.append((suite, folder, trial, LEARNED_METHODS))
        out += [(suite, folder, trial, (f"dt-td3-{c}", f"td3-{c}")) for c in ONE_CHANGES]
        family = tuple(m for m in METHODS if m.endswith(f"-{RECIPES[suite]}"))
        seeds = Path("study") / "seeds" if suite == "paper" else folder / "seeds"
        out.append((suite, folder, seeds, family))
    return out


def _row(suite: str, claim: str, a: str, b: str, got: dict) -> str:
    runs = got["runs"]
    done_a, done_b = got["completed"]
    untestable = done_a == 0 and done_b == 0
    time = "untestable: 0 % completed" if untestable else _cell(got["time"], runs)
    budget = "; ".join(_budget(u) for u in got["updates"])
    return (
        f"| {suite} | {claim} | `{a}` vs `{b}` | {runs[0]}, {runs[1]} | {budget} | "
        f"{done_a:.0%}, {done_b:.0%} | {got['crashed'][0]}, {got['crashed'][1]} | "
        f"{_cell(got['convergence'], runs)} | {_cell(got['collisions'], runs)} | "
        f"{_cell(got['safety'], runs)} | {time} |"
    )


def _budget(updates_per_run: list[int]) -> str:
    """One side's updates a run: one number where every run has the same, else a range."""
    if not updates_per_run:
        return "?"
    lo, hi = min(updates_per_run), max(updates_per_run)
    text = f"{lo:,}" if lo == hi else f"{lo:,}-{hi:,}"
    return text.replace(",", " ")


def _cell(p: dict | float | None, runs: tuple[int, int]) -> str:
    return f"{_p(p)}: {verdict(p, runs)}"


def one_change_table(root: Path | None = None, models: Path = MODELS_DIR) -> str:
    """Which single change lets the paper's agent fly (issue 35, item 3), as Markdown.

    One row per faithful TD3 method and per one-change variant of it
    (:data:`skytwin.methods.ONE_CHANGES`): its shipped runs and their updates, and the
    100 held-out cities flown by its default run (``results/evaluation/<m>.json``).
    """
    from skytwin.methods import ONE_CHANGES

    root = root or results_dir() / "evaluation"
    lines = [
        "| method | the change | runs | updates a run | completed | GUs served | averted "
        "| crash-free | mission time [s] |",
        "|---" * 9 + "|",
    ]
    for base in ("dt-td3", "td3"):
        rows = [(base, "none (the paper's)")]
        rows += [(f"{base}-{s}", what) for s, (what, _) in ONE_CHANGES.items()]
        for name, what in rows:
            lines.append(_change_row(name, what, root, models))
    return "\n".join(lines)


def _change_row(name: str, what: str, root: Path, models: Path) -> str:
    seeds = sorted(p.stem.removeprefix("seed-") for p in (models / name).glob("seed-*.json"))
    path = root / f"{name}.json"
    if not seeds or not path.is_file():
        return f"| `{name}` | {what} | 0 | - | not trained yet | | | | |"
    agg = json.loads(path.read_text(encoding="utf-8"))["aggregate"]
    t = agg.get("mission_time_s_mean")
    budget = ", ".join(
        f"{u:,}".replace(",", " ") for u in sorted(set(updates(name, seeds, models)))
    )
    return (
        f"| `{name}` | {what} | {len(seeds)} | {budget} | {agg['completion_rate']:.0%} | "
        f"{agg['served_mean']:.2f} | {agg['averted_mean']:.1f} | {agg['crash_free_rate']:.0%} | "
        f"{'-' if t is None else f'{t:.1f}'} |"
    )
