"""After a run: choose its policy on more validation cities, and ship it.

What: :func:`select_policy` flies a run's best-validated and last policy on
``SELECTION_CITIES`` validation cities and keeps the better (``selection.json``);
:func:`ship_run` copies the chosen file, its record and the run's logs into the
repository (``models/``, ``results/train/``). Why apart: shipping reads a finished run
folder and never the live run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import torch

from skytwin.config import Config
from skytwin.learning.learner import TrainingError
from skytwin.seeds import VALIDATION_SEED_BASE

SELECTION_CITIES = 30


POLICY_FILES = ("policy.pt", "policy_last.pt")


def select_policy(
    method: str,
    run_dir: str | Path,
    cities: int = SELECTION_CITIES,
    workers: int | None = None,
    cfg: Config | None = None,
) -> dict[str, Any]:
    """Choose between a run's best-validated and last policy on more validation cities.

    The in-training validation sees only ``VALIDATION_EPISODES`` cities, so its best
    policy can be a lucky draw. This flies both ``policy.pt`` and ``policy_last.pt`` on
    ``cities`` validation cities ``scene_from_seed(cfg, 3 * 10**6 + j)`` (disjoint from
    the held-out evaluation set) and keeps the one with the higher completion rate, then
    the shorter mean mission time. Writes ``selection.json`` in the run folder, which
    :func:`ship_run` follows.

    Returns:
        ``{"chosen", "cities", "candidates": {file: aggregate}}``.
    """
    from skytwin.evaluate import HELDOUT_SEED_BASE, evaluate

    run_dir = Path(run_dir)
    first = VALIDATION_SEED_BASE - HELDOUT_SEED_BASE  # the same offset in every seed block
    indices = range(first, first + cities)
    candidates = {}
    for name in (n for n in POLICY_FILES if (run_dir / n).exists()):
        result = evaluate(method, cfg, indices, policy_path=run_dir / name, workers=workers)
        candidates[name] = result["aggregate"]
    if not candidates:
        raise TrainingError(f"{run_dir} holds none of {POLICY_FILES}")

    def score(name: str) -> tuple[float, float]:
        agg = candidates[name]
        return agg["completion_rate"], -(agg["mission_time_s_mean"] or math.inf)

    record = {"chosen": max(candidates, key=score), "cities": cities, "candidates": candidates}
    (run_dir / "selection.json").write_text(json.dumps(record, indent=2) + "\n", "utf-8")
    return record


def ship_run(
    name: str,
    run_dir: str | Path,
    models_dir: str | Path = "models",
    logs_dir: str | Path = "results/train",
    overwrite: bool = False,
) -> dict[str, Any]:
    """Copy a run's deployable outputs into the repository.

    A shipped ``models/<name>.pt`` is replaced only with ``overwrite=True``.

    Writes ``models/<name>.pt`` (the run's ``policy.pt``, or the file its
    ``selection.json`` chose (:func:`select_policy`): actor weights only),
    ``models/<name>.json`` (how it was trained: the record stored in the policy file,
    plus the run's final ``policy.json`` when the run has finished, and the run's
    ``selection.json`` when a choice between its policies was made afterwards) and
    ``results/train/<name>.csv`` / ``<name>_eval.csv`` (the per-episode and validation logs).

    Returns:
        The JSON record written.

    Raises:
        TrainingError: ``models/<name>.pt`` exists (without ``overwrite``), or the
            run's selection names an unknown file.
    """
    import shutil

    run_dir, models_dir, logs_dir = Path(run_dir), Path(models_dir), Path(logs_dir)
    if (models_dir / f"{name}.pt").exists() and not overwrite:
        raise TrainingError(
            f"{models_dir / f'{name}.pt'} is already shipped; pass overwrite=True to replace it"
        )
    models_dir.mkdir(parents=True, exist_ok=True)
    logs_dir.mkdir(parents=True, exist_ok=True)
    selection = None
    if (run_dir / "selection.json").exists():
        selection = json.loads((run_dir / "selection.json").read_text("utf-8"))
    chosen = (selection or {}).get("chosen", "policy.pt")
    if chosen not in POLICY_FILES:
        raise TrainingError(f"selection.json chose {chosen!r}; allowed: {POLICY_FILES}")
    policy = torch.load(run_dir / chosen, map_location="cpu", weights_only=True)
    final = run_dir / "policy.json"
    record = {"policy_meta": policy["meta"], "finished": final.exists()}
    if final.exists():
        record["run"] = json.loads(final.read_text(encoding="utf-8"))
    if selection is not None:
        record["selection"] = selection
    shutil.copyfile(run_dir / chosen, models_dir / f"{name}.pt")
    for src, dst in (("train.csv", f"{name}.csv"), ("eval.csv", f"{name}_eval.csv")):
        if (run_dir / src).exists():
            shutil.copyfile(run_dir / src, logs_dir / dst)
    summary = record.get("run", policy["meta"])
    keys = ("method", "seed", "steps", "episodes", "updates", "wall_time_s", "config")
    record = {k: summary[k] for k in keys} | record
    (models_dir / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n", "utf-8")
    return record
