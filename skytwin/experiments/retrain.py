"""``skytwin reproduce --retrain``: train the four learned methods afresh, then plot.

Each method trains as its shipped policy was trained (the run record in
``models/<method>.json``: steps, seed, preset, update frequency, wall-time cap, ...; the defaults of
:class:`skytwin.learning.spec.RunSpec` where there is no record), ``steps`` overriding the
length. Runs go to ``runs/reproduce/<method>/`` and train in parallel on the budget's
backend (one method per worker, one torch thread each); a run folder that already
holds a checkpoint is resumed, so an interrupted ``--retrain`` picks up where it
stopped. The figures then use the new ``policy.pt`` files and ``train.csv`` logs
(copied to ``runs/reproduce/logs/<method>.csv``).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

from skytwin.experiments.common import LEARNED_METHODS, Budget
from skytwin.paths import models_dir, results_dir
from skytwin.tasks import run_tasks

RUNS_DIR = results_dir().parent / "runs" / "reproduce"
MODELS_DIR = models_dir()


def shipped_spec(method: str, steps: int | None = None) -> Any:
    """The ``RunSpec`` (:mod:`skytwin.learning.method_run`) ``models/<method>.json`` records.

    With ``steps`` at or below the run's learning starts (a quick retrain), learning
    starts after half of them: a run without an update is refused (issue 24).
    """
    from skytwin.learning.spec import RunSpec

    path = MODELS_DIR / f"{method}.json"
    record = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {}
    known = {f.name for f in dataclasses.fields(RunSpec)}
    run = _run_record(record)
    spec = RunSpec(**{k: v for k, v in run.items() if k in known})
    if not steps:
        return spec
    from skytwin.config import TD3Config

    default = TD3Config().learning_starts
    starts = spec.learning_starts if spec.learning_starts is not None else default
    if steps <= starts:  # a shortened retrain still learns: random steps for half of it
        return replace(spec, steps=steps, learning_starts=steps // 2)
    return replace(spec, steps=steps)


def _run_record(record: dict) -> dict:
    """The RunSpec fields of a ``models/<method>.json`` (``shipping.ship_run``)."""
    for holder in (record.get("run"), record.get("policy_meta"), record):
        if isinstance(holder, dict) and isinstance(holder.get("run"), dict):
            return holder["run"]
    return {}


def _train_one(task: tuple[str, int | None, str]) -> dict:
    from skytwin.learning.method_run import train_method
    from skytwin.methods import get_method

    method, steps, root = task
    out = Path(root) / method
    resume = (out / "checkpoint.pt").exists()
    return train_method(get_method(method), shipped_spec(method, steps), out, resume=resume)


def retrain_all(
    budget: Budget, steps: int | None = None, echo=print, runs_dir: Path = RUNS_DIR
) -> Budget:
    """Train every learned method; the budget with their new policies and logs.

    Args:
        budget: the figures' budget (its backend and workers also run the training).
        steps: env steps per method (None: as shipped).
        echo: progress printer.
        runs_dir: where the runs go.
    """
    echo(f"training {', '.join(LEARNED_METHODS)} into {runs_dir} (steps: {steps or 'as shipped'})")
    tasks = [(m, steps, str(runs_dir)) for m in LEARNED_METHODS]
    records = run_tasks(_train_one, tasks, budget.backend, budget.workers, budget.address)
    logs = runs_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    for method, record in zip(LEARNED_METHODS, records, strict=True):
        shutil.copyfile(runs_dir / method / "train.csv", logs / f"{method}.csv")
        echo(
            f"trained {method}: {record['episodes']} episodes, {record['wall_time_s'] / 60:.1f} min"
        )
    policies = {m: r["policy"] for m, r in zip(LEARNED_METHODS, records, strict=True)}
    return replace(budget, policies={**budget.policies, **policies}, train_dir=logs)
