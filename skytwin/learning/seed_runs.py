"""Seeds as an axis of a training: one run per seed, side by side, and what each run took.

``skytwin train --method M --seeds A:B --out DIR`` trains ``DIR/seed-<s>/`` for every
seed s in A..B-1 (each an ordinary, resumable run folder with its own lock and record),
as tasks of the one task runner (:mod:`skytwin.tasks`: a local process pool with one
torch thread each, or Ray tasks), and writes ``DIR/summary.json``: per seed the steps,
episodes, updates, wall time, the best validation and the env step at which validation
first reached :data:`TARGET_COMPLETION` completion.

Shipping (:func:`ship_seeds`): ``models/<method>/seed-<s>.pt`` with its record and logs
(``results/train/<method>/seed-<s>.csv``); the method's default policy
``models/<method>.pt`` is the lowest seed's, never the best one (choosing the best of
several runs would report a lucky draw as the method).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any

from skytwin.config import Config, from_dict, to_dict

TARGET_COMPLETION = 0.95
"""The validation completion whose first step each run's summary records."""


def seed_dir(out: str | Path, seed: int) -> Path:
    """The run folder of ``seed`` under ``out``."""
    return Path(out) / f"seed-{seed}"


def _train_one(task: tuple) -> dict[str, Any]:
    """One seed's run (a task of :func:`skytwin.tasks.run_tasks`)."""
    from skytwin.learning.method_run import train_method
    from skytwin.learning.spec import RunSpec
    from skytwin.methods import get_method

    name, spec_fields, cfg_tree, out, resume = task
    spec = RunSpec(**spec_fields)
    record = train_method(get_method(name), spec, out, resume=resume, cfg=from_dict(cfg_tree))
    return {"seed": spec.seed, "policy": record["policy"]}


def train_seeds(
    method: Any,
    spec: Any,
    seeds: range,
    out: str | Path,
    cfg: Config,
    resume: bool = False,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
) -> dict[str, Any]:
    """Train ``method`` once per seed into ``out/seed-<s>``; returns and writes the summary."""
    from skytwin.tasks import run_tasks

    tasks = [
        (method.name, dataclasses.asdict(dataclasses.replace(spec, seed=s)), to_dict(cfg),
         str(seed_dir(out, s)), resume)
        for s in seeds
    ]  # fmt: skip
    run_tasks(_train_one, tasks, backend, workers, address)
    summary = summarize(out, seeds)
    (Path(out) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def first_step_at(eval_csv: Path, completion: float = TARGET_COMPLETION) -> int | None:
    """The env step of the first validation with completion >= ``completion`` (None: never)."""
    if not eval_csv.is_file():
        return None
    train = eval_csv.with_name("train.csv")
    steps = {}
    if train.is_file():
        with train.open() as f:
            steps = {row["episode"]: int(float(row["step"])) for row in csv.DictReader(f)}
    with eval_csv.open() as f:
        for row in csv.DictReader(f):
            if float(row.get("completion_rate") or 0) >= completion:
                return steps.get(row["episode"])
    return None


def summarize(out: str | Path, seeds: range) -> dict[str, Any]:
    """Per seed: the run's record (steps, wall time, best validation) and time to target."""
    runs = {}
    for s in seeds:
        run = seed_dir(out, s)
        record = (
            json.loads((run / "policy.json").read_text()) if (run / "policy.json").is_file() else {}
        )
        runs[str(s)] = {
            "steps": record.get("steps"),
            "episodes": record.get("episodes"),
            "updates": record.get("updates"),
            "wall_time_s": record.get("wall_time_s"),
            "best_validation": record.get("best_validation"),
            f"first_step_completion_{TARGET_COMPLETION:g}": first_step_at(run / "eval.csv"),
        }
    return {"seeds": [int(s) for s in seeds], "runs": runs}


def ship_seeds(
    name: str,
    out: str | Path,
    seeds: range,
    models: str | Path = "models",
    logs: str | Path = "results/train",
    overwrite: bool = False,
    default: bool = True,
) -> list[dict[str, Any]]:
    """Ship every seed's run as ``models/<name>/seed-<s>.pt``.

    The lowest seed's policy (and record) is also the default ``models/<name>.pt``, unless
    ``default=False``: a study of several shorter runs beside a longer shipped default,
    whose flights (and committed results) stay as they are.
    """
    from skytwin.learning.shipping import ship_run

    records = []
    for s in seeds:
        run = seed_dir(out, s)
        rec = ship_run(f"seed-{s}", run, Path(models) / name, Path(logs) / name, overwrite)
        summary = summarize(out, range(s, s + 1))["runs"][str(s)]
        record_path = Path(models) / name / f"seed-{s}.json"
        record_path.write_text(json.dumps(rec | {"seed_run": summary}, indent=2) + "\n")
        records.append(rec)
    if not default:
        return records
    first = min(seeds)
    for ext in ("pt", "json"):
        src = Path(models) / name / f"seed-{first}.{ext}"
        dst = Path(models) / f"{name}.{ext}"
        if dst.exists() and not overwrite:
            raise FileExistsError(f"{dst} is already shipped; pass overwrite=True to replace it")
        shutil.copyfile(src, dst)
    return records


def run_policies(name: str, models: str | Path) -> dict[int, Path]:
    """Seed -> shipped policy of every run of method ``name`` (``models/<name>/seed-*.pt``)."""
    folder = Path(models) / name
    found = {}
    for path in sorted(folder.glob("seed-*.pt")):
        try:
            found[int(path.stem.split("-", 1)[1])] = path
        except ValueError:
            continue
    return dict(sorted(found.items()))


def evaluate_runs(
    method: Any, cfg: Config, indices: Any, policies: dict[int, Path], **kwargs: Any
) -> dict[str, Any]:
    """Fly every run's policy on the same held-out cities.

    Returns:
        ``{"method", "config", "runs": {seed: {"policy", "aggregate", "scenarios"}},
        "aggregate": the mean of the runs' aggregates}`` (each run as ``evaluate``).

    Raises:
        EvaluationInterrupted: Ctrl-C; it holds the runs flown so far (the last one
            partial, a run with no mission left out), marked partial.
    """
    from skytwin.evaluate import EvaluationInterrupted, evaluate

    def run_of(result: dict) -> dict:
        return {k: result[k] for k in ("policy", "aggregate", "scenarios")}

    runs = {}
    for seed, path in policies.items():
        try:
            result = evaluate(method, cfg, indices, policy_path=path, **kwargs)
        except EvaluationInterrupted as stop:
            if stop.partial["scenarios"]:
                runs[str(seed)] = run_of(stop.partial)
            done = sum(len(r["scenarios"]) for r in runs.values())
            marks = {"partial": True, "missions_done": done}
            marks["missions_planned"] = len(policies) * len(indices)
            flown = runs_result(method.name, stop.partial["config"], runs) if runs else {}
            raise EvaluationInterrupted(flown | marks) from None
        runs[str(seed)] = run_of(result)
    return runs_result(method.name, result["config"], runs)


def runs_result(method: str, config: dict, runs: dict[str, dict]) -> dict[str, Any]:
    """An evaluation over runs from its runs: the mean of their aggregates beside them.

    Also how runs evaluated at different times join one file (``merge_runs``): each run
    flies deterministically, so a run's rows do not depend on the others.
    """
    keys = [k for k, v in next(iter(runs.values()))["aggregate"].items() if _number(v)]
    mean = {
        k: _mean([r["aggregate"][k] for r in runs.values()])
        for k in keys
        if all(_number(r["aggregate"].get(k)) for r in runs.values())
    }
    return {"method": method, "config": config, "runs": runs, "aggregate": mean}


def merge_runs(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """Two evaluations over runs of one method on one config as one (``new`` wins a seed).

    The configs are compared as configs (a section a file predates holds its defaults).

    Raises:
        ValueError: other methods, configs or cities.
    """
    from skytwin.config import from_dict

    runs = [run for e in (old, new) for run in e["runs"].values()]
    cities = [[r["scenario"] for r in run["scenarios"]] for run in runs]
    same = old["method"] == new["method"] and from_dict(old["config"]) == from_dict(new["config"])
    if not same or any(c != cities[0] for c in cities):
        raise ValueError("merge_runs: the evaluations differ in method, config or cities")
    return runs_result(new["method"], new["config"], {**old["runs"], **new["runs"]})


def _mean(values: list) -> float | int:
    """The mean; an integer when every value is the same integer (counts)."""
    if all(isinstance(v, int) for v in values) and len(set(values)) == 1:
        return values[0]
    return float(sum(values) / len(values))


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def parse_runs(text: str, available: dict[int, Path]) -> dict[int, Path]:
    """``all`` or ``0,2,3``: the chosen runs of ``available``.

    Raises:
        ValueError: no shipped run, or a seed that was not shipped.
    """
    if not available:
        raise ValueError("--runs: no shipped run (models/<method>/seed-<s>.pt)")
    if text == "all":
        return available
    try:
        chosen = [int(s) for s in text.split(",")]
    except ValueError:
        raise ValueError(f"--runs {text!r}: give all or seeds like 0,1,2") from None
    missing = [s for s in chosen if s not in available]
    if missing:
        raise ValueError(f"--runs {text!r}: seeds {missing} not shipped; have {list(available)}")
    return {s: available[s] for s in chosen}
