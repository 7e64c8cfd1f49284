"""Shared pieces of the figure scripts: budgets, parallel backends, sweeps, statistics.

Every sweep figure flies the paper's four learned methods and the two planners on
held-out scenarios (scenario ``i`` is ``scene_from_seed(cfg, 10**6 + i)``, the same
cities for every method, see :mod:`skytwin.evaluate`) with the missions of a sweep
spread over a backend:

- ``local``: a process pool over the machine's cores (``workers``, default all), or in
  this process when ``workers == 1``;
- ``ray``: the same tasks as Ray tasks, on the cluster at ``address`` or on a local Ray
  instance started for the run (the optional extra: ``pip install 'skytwin[ray]'``).

Statistics: a point is the mean over the scenarios with a 95% confidence interval
from Student's t (``t_{0.975, n-1} s / sqrt(n)``). Mission time is given two ways
(our choice; the paper does not say how it treats failures): over completed missions
only, and *capped*, where a failed mission (not every GU served, or a crash) counts
as the episode limit ``T delta_s`` (600 s), so that every point averages all scenarios.
The plots draw the capped mean; the CSV carries both and the number of failures.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.config import Config, from_dict, to_dict
from skytwin.methods import METHODS, select, tagged
from skytwin.paths import results_dir, shipped
from skytwin.tasks import BACKENDS, run_tasks
from skytwin.threads import one_thread

FIGURES_DIR = results_dir() / "figures"
"""The committed figures and their CSVs (the report reads them; written only when asked)."""
OUTPUT_DIR = results_dir() / "reproduce"
"""Where ``figure`` and ``reproduce`` write by default: an ignored folder, never a tracked
file (``--out results/figures`` regenerates the committed figures)."""
TRAIN_DIR = shipped("results/train")
"""The shipped training logs (the convergence figures read them)."""
LEARNED_METHODS = tuple(tagged("paper"))
"""The paper's four methods, from the registry (``Method.faithful``)."""
PLANNERS = select(kind="planner", without=("energy",))
"""The time planners (the least-energy reference is flown where energy is compared)."""
SWEEP_METHODS = LEARNED_METHODS + PLANNERS
EGO_METHODS = select(kind="learned", state="ego", substitute=True, train_obstacle_ratio=None)
"""Our documented change (egocentric state, trained and flown with the substituting
shield), one per paper method, so the paper's DT and TD3-vs-DDPG claims are also checked
on policies that learned to fly within this machine's training budget."""
MAP_METHODS = tuple(
    name
    for name, m in METHODS.items()
    if m.learned and m.state == "maps" and not m.faithful and not m.one_change
)
"""The paper's map state read by conv nets, with the heading relative to the target,
the substituting shield and the clamped band (every such method of the registry; one
without a shipped policy or training log is left out where it would be flown or drawn)."""
SCRIPTED_METHODS = ("scripted-map-cone", "scripted-ego-safe")
"""The yardsticks that learn nothing (a fixed action in each variant family's env)."""
EXTRA_METHODS = MAP_METHODS + EGO_METHODS + SCRIPTED_METHODS
"""Beyond the paper: flown by the sweeps when their models are shipped (scripted: always)."""
TRAINED_GROUPS = {
    "paper": LEARNED_METHODS,
    "map-state": MAP_METHODS,
    "ego-safe": (*EGO_METHODS, "dt-td3-ego-mix"),
}
"""The training-curve figures draw one panel per group (their episodes differ)."""


@dataclass(frozen=True)
class Budget:
    """How much each figure computes, and where.

    Attributes:
        scenarios: held-out scenarios per sweep point (the issue asks for >= 50).
        points: sweep points per sweep figure, spread evenly over the paper's range
            (None: every point of the figure's grid).
        methods: methods the sweeps fly (None: the six, plus the variants beyond the
            paper of ``EXTRA_METHODS`` whose model is shipped; see :func:`sweep_methods`).
        backend: ``local`` or ``ray``.
        workers: processes (local) or CPUs of a local Ray instance; None: all cores.
        address: Ray cluster address (None: start a local instance).
        chunk: scenarios per task (a task loads its policy once).
        policies: policy file per learned method (default ``models/<name>.pt``).
        train_dir: folder of the per-episode training logs ``<method>.csv``.
        showcase: the method flown for the state and trajectory figures.
        scene: a scenario file the trajectory figure flies instead of held-out cities.
    """

    scenarios: int = 50
    points: int | None = None
    methods: tuple[str, ...] | None = None
    backend: str = "local"
    workers: int | None = None
    address: str | None = None
    chunk: int = 10
    policies: dict[str, str] = field(default_factory=dict)
    train_dir: Path = TRAIN_DIR
    showcase: str = "dt-td3"
    scene: str | None = None

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend = {self.backend!r}; allowed: {', '.join(BACKENDS)}")
        if self.scenarios < 1 or self.chunk < 1:
            raise ValueError(f"scenarios = {self.scenarios}, chunk = {self.chunk}: both >= 1")
        if self.points is not None and self.points < 1:
            raise ValueError(f"points = {self.points}; allowed: None or >= 1")

    def policy(self, method: str) -> str | None:
        """The policy file of ``method`` (None: the method's default)."""
        path = self.policies.get(method)
        return str(path) if path else None

    def policy_exists(self, method: str) -> bool:
        """Whether ``method`` can fly: not learned, or its policy file is there."""
        from skytwin.methods import get_method

        m = get_method(method)
        return not m.learned or Path(self.policy(method) or m.default_policy_path).exists()


def sweep_methods(budget: Budget) -> tuple[str, ...]:
    """``budget.methods``, or the paper's six plus those of ``EXTRA_METHODS`` shipped."""
    if budget.methods is not None:
        return budget.methods
    return SWEEP_METHODS + tuple(m for m in EXTRA_METHODS if budget.policy_exists(m))


def with_budget(budget: Budget | None, **changes: Any) -> Budget:
    """``budget`` (default: the full one) with fields replaced."""
    return replace(budget or Budget(), **changes)


# ---------------------------------------------------------------- statistics


def mean_ci(values: Iterable[float], confidence: float = 0.95) -> tuple[float, float, int]:
    """Mean, half-width of its Student-t confidence interval, and the count.

    Non-finite values and None are left out. Fewer than two values give a nan
    half-width (no interval); none give (nan, nan, 0).
    """
    from scipy import stats

    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return math.nan, math.nan, 0
    if x.size == 1:
        return float(x[0]), math.nan, 1
    sem = x.std(ddof=1) / math.sqrt(x.size)
    half = float(stats.t.ppf(0.5 + confidence / 2, x.size - 1) * sem)
    return float(x.mean()), half, int(x.size)


def rolling(values: Sequence[float], window: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Trailing moving mean and standard deviation over ``window`` episodes.

    The first ``window - 1`` entries use the episodes seen so far (no padding), so
    the curve starts at the first episode. This is the paper's "uniformly smoothed"
    curve and the std behind its band of half a standard deviation.

    Args:
        values: (N,) per-episode values.
        window: sliding window length [episodes], >= 1.

    Returns:
        (N,) means and (N,) population standard deviations.
    """
    if window < 1:
        raise ValueError(f"window = {window}; allowed >= 1")
    x = np.asarray(values, dtype=float)
    c1 = np.concatenate([[0.0], np.cumsum(x)])
    c2 = np.concatenate([[0.0], np.cumsum(x * x)])
    hi = np.arange(1, x.size + 1)
    lo = np.maximum(hi - window, 0)
    n = hi - lo
    mean = (c1[hi] - c1[lo]) / n
    var = np.maximum((c2[hi] - c2[lo]) / n - mean**2, 0.0)
    return mean, np.sqrt(var)


# ---------------------------------------------------------------- sweeps


@dataclass(frozen=True)
class SweepTask:
    """A chunk of held-out scenarios for one method at one sweep point (picklable)."""

    method: str
    value: float
    config: dict
    indices: tuple[int, ...]
    policy: str | None


def grid_points(
    values: Sequence[float], points: int | None, anchor: float | None = None
) -> list[float]:
    """``points`` values of ``values`` spread evenly, both ends kept (None: all).

    With ``anchor`` (the paper's default scenario, e.g. 10 Mbit or 10 GUs) in
    ``values``, the pick nearest to it is replaced by it (an interior one from 3 points
    up; with 2 points the nearer end; with 1 point it is the point): the default
    scenario is then in every sweep and flown once for all of them.
    """
    values = list(values)
    if points is None or points >= len(values):
        return values
    if points == 1:  # the default scenario when the grid holds it, else the middle
        return [anchor] if anchor in values else [values[len(values) // 2]]
    picks = sorted(set(np.round(np.linspace(0, len(values) - 1, points)).astype(int)))
    if anchor in values and values.index(anchor) not in picks:
        inner = picks[1:-1] if points >= 3 else picks
        nearest = min(inner, key=lambda i: abs(values[i] - anchor))
        picks = sorted(set(picks) - {nearest} | {values.index(anchor)})
    return [values[i] for i in picks]


def point_config(cfg: Config, knob: str, value: float | str) -> Config:
    """``cfg`` with the sweep knob set: ``data_mbit``, ``users``, ``obstacle_ratio`` or
    ``radio_model`` (a ``radio.model`` name)."""
    from skytwin.evaluate import scenario_config

    if knob == "radio_model":
        return cfg.override({"radio.model": str(value)})
    if knob == "users":
        return scenario_config(cfg, users=int(value))
    if knob == "data_mbit":
        return scenario_config(cfg, data_mbit=float(value))
    if knob == "obstacle_ratio":
        return scenario_config(cfg, obstacle_ratio=float(value))
    raise ValueError(
        f"sweep knob = {knob!r}; allowed: users, data_mbit, obstacle_ratio, radio_model"
    )


def sweep_tasks(cfg: Config, knob: str, values: Sequence[float], budget: Budget) -> list:
    """Every (method, point, chunk of scenarios) task of a sweep."""
    chunks = [
        tuple(range(lo, min(lo + budget.chunk, budget.scenarios)))
        for lo in range(0, budget.scenarios, budget.chunk)
    ]
    tasks = []
    for value in values:
        tree = to_dict(point_config(cfg, knob, value))
        for method in sweep_methods(budget):
            pol = budget.policy(method)
            tasks += [SweepTask(method, value, tree, idx, pol) for idx in chunks]
    return tasks


def fly_chunk(task: SweepTask) -> list[dict]:
    """Fly one task's scenarios with :func:`skytwin.evaluate.evaluate` in this process.

    A scenario that raises (say, a city that cannot be generated) gives a row with
    ``error`` set and ``completed`` False instead of failing the whole sweep; a
    missing or unusable policy (``MethodError``) stops it. Each row
    gets ``fly_s``, the task's wall time per scenario [s] (what a mission costs).
    """
    import time

    from skytwin.evaluate import evaluate
    from skytwin.methods import MethodError

    cfg = from_dict(task.config)
    start = time.perf_counter()
    try:
        rows = evaluate(task.method, cfg, task.indices, task.policy, workers=1)["scenarios"]
        return [r | {"fly_s": (time.perf_counter() - start) / len(rows)} for r in rows]
    except MethodError:
        raise  # a missing or unusable policy fails every scenario: stop the sweep
    except Exception as exc:  # noqa: BLE001 - isolate the failing scenario below
        if len(task.indices) == 1:
            return [_error_row(task.indices[0], exc)]
    return [r for i in task.indices for r in fly_chunk(replace(task, indices=(i,)))]


def _error_row(index: int, exc: Exception) -> dict:
    from skytwin.evaluate import HELDOUT_SEED_BASE

    return {
        "scenario": index,
        "seed": HELDOUT_SEED_BASE + index,
        "error": f"{type(exc).__name__}: {exc}",
        "completed": False,
        "mission_time_s": None,
        "crashes": 0,
    }


_FLOWN: dict[str, list[dict]] = {}
"""Rows of tasks already flown in this process (sweeps share their default point)."""


def _task_key(task: SweepTask) -> str:
    stamp = (
        Path(task.policy).stat().st_mtime_ns if task.policy and Path(task.policy).exists() else 0
    )
    return json.dumps([task.method, task.config, task.indices, task.policy, stamp], sort_keys=True)


def sweep_rows(
    cfg: Config, knob: str, values: Sequence[float], budget: Budget
) -> dict[tuple[float, str], list[dict]]:
    """(point, method) -> the scenario rows flown there (tasks flown before are reused)."""
    tasks = sweep_tasks(cfg, knob, values, budget)
    todo = [t for t in tasks if _task_key(t) not in _FLOWN]
    outputs = run_tasks(fly_chunk, todo, budget.backend, budget.workers, budget.address)
    _FLOWN.update({_task_key(t): rows for t, rows in zip(todo, outputs, strict=True)})
    grouped: dict[tuple[float, str], list[dict]] = {}
    for task in tasks:
        grouped.setdefault((task.value, task.method), []).extend(_FLOWN[_task_key(task)])
    return grouped


def run_sweep(cfg: Config, knob: str, values: Sequence[float], budget: Budget) -> list[dict]:
    """Fly every method at every point; one summary row per (point, method).

    A task flown before in this process with the same method, config, scenarios and
    policy file is not flown again (``users = 10`` and ``data_mbit = 10`` are the same
    scenario).
    """
    grouped = sweep_rows(cfg, knob, values, budget)
    limit_s = cfg.slot.max_slots * cfg.slot.slot_s
    return [summarize(knob, v, m, rows, limit_s) for (v, m), rows in grouped.items()]


def summarize(knob: str, value: float, method: str, rows: list[dict], limit_s: float) -> dict:
    """One CSV row: counts, mission time (completed and capped) with 95% CIs, safety."""
    from skytwin.evaluate import aggregate

    ok = [r for r in rows if "error" not in r]
    agg = aggregate(ok) if ok else {}
    done = [r["mission_time_s"] for r in ok if r["completed"]]
    capped = [r["mission_time_s"] if r["completed"] else limit_s for r in rows]
    t_mean, t_ci, _ = mean_ci(done)
    c_mean, c_ci, _ = mean_ci(capped)
    return {
        knob: value,
        "method": method,
        "missions": len(rows),
        "completed": len(done),
        "failed": len(rows) - len(done),
        "crashed_missions": sum(1 for r in ok if r["crashes"] > 0),
        "errors": len(rows) - len(ok),
        "completion_rate": len(done) / len(rows),
        "limit_s": limit_s,
        "mission_time_s_mean": t_mean,
        "mission_time_s_ci95": t_ci,
        "mission_time_capped_s_mean": c_mean,
        "mission_time_capped_s_ci95": c_ci,
        "served_mean": agg.get("served_mean"),
        "averted_mean": agg.get("averted_mean"),
        "crashes_total": agg.get("crashes_total", 0),
        "path_length_m_mean": agg.get("path_length_m_mean"),
        "energy_j_mean": agg.get("energy_j_mean"),
        "energy_j_ci95": mean_ci(r["energy_j"] for r in ok if "energy_j" in r)[1],
        "fly_s_mean": mean_ci(r.get("fly_s") for r in rows)[0],
        "first_error": next(
            (f"scenario {r['scenario']}: {r['error']}" for r in rows if "error" in r), ""
        ),
    }


# ---------------------------------------------------------------- files


class MissingDataError(FileNotFoundError):
    """A figure's input data is absent (repository data that a wheel install lacks)."""


def out_dir(out: str | Path | None) -> Path:
    """The output folder (default :data:`OUTPUT_DIR`), created."""
    path = Path(out) if out is not None else OUTPUT_DIR
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_csv(rows: Sequence[dict], path: Path) -> Path:
    """Rows of dicts to CSV (columns: union of keys, in first-seen order)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, columns)
        writer.writeheader()
        writer.writerows([{k: _cell(row.get(k)) for k in columns} for row in rows])
    return path


def _cell(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return "" if value is None else value


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """A CSV file as a list of row dicts (strings)."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def number(text: str | None) -> float:
    """A CSV cell as float; empty, None or 'nan' give nan; True/False give 1/0."""
    if text in (None, "", "None", "nan"):
        return math.nan
    if text in ("True", "False"):
        return float(text == "True")
    return float(text)


# ---------------------------------------------------------------- one mission


def showcase_flyer(cfg: Config, budget: Budget) -> tuple[Any, Any, Config]:
    """(env, policy, cfg) of ``budget.showcase``."""
    from skytwin.agents.policies import load_policy
    from skytwin.env.factory import make_env
    from skytwin.methods import get_method

    one_thread()
    method = get_method(budget.showcase)
    return make_env(method, cfg), load_policy(method, cfg, budget.policy(method.name)), cfg


def policies_in(folder: str | Path | None) -> dict[str, str]:
    """``{method: folder/<method>.pt}`` for the learned methods whose file is there."""
    from skytwin.methods import LEARNED

    if folder is None:
        return {}
    found = {m: Path(folder) / f"{m}.pt" for m in LEARNED}
    return {m: str(p) for m, p in found.items() if p.exists()}
