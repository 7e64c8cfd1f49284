"""The paper's claims over training runs, on the ``paper`` cities (issue 22, item 4).

``skytwin study`` prints :func:`blocks`, from committed files (nothing is flown):

- over runs: each study method's mean normalised score (the rank) and IQM
  (:mod:`skytwin.experiments.statistics.runstats`: oracle time / method time, 0 for a failed
  mission) with its bootstrap interval over runs (``--bootstrap stratified``: rliable's
  stratified bootstrap), then the probability of improvement of
  the paper's pairs: DT over no DT, TD3 over DDPG, and each learner over its fixed-action
  yardstick (``skytwin.methods.yardstick``), ``dt-td3-ego-mix`` also over ``td3-ego-safe``;
- per run: steps, wall time and the first step at which validation reached 95 %
  completion, from its record (``models/<method>/seed-<s>.json``, ``seed_run``).

The study's runs are a shorter recipe than the shipped single runs (``models/<m>.pt``),
so their evaluations are kept apart, in ``results/evaluation/study/seeds/<m>.json``
(``skytwin evaluate --method M --runs all --json ...``): the paper card and tables keep
reading the shipped policies, and the oracle and the yardsticks come from the paper's
folder.
"""

from __future__ import annotations

import json
from pathlib import Path

from skytwin.experiments.figures.fig_card import ORACLE, evaluation_folder, load_runs
from skytwin.experiments.tables.hard import run_table
from skytwin.methods import METHODS, paired, yardstick
from skytwin.paths import models_dir

STUDY = (
    "dt-td3-map-narrow", "td3-map-narrow", "dt-ddpg-map-narrow", "ddpg-map-narrow",
    "dt-td3-ego-mix", "td3-ego-safe",
)  # fmt: skip
"""The methods retrained over seeds: the narrow map-state four and the ego pair."""


def study_folder() -> Path:
    """Where the study's evaluations over runs are committed."""
    return evaluation_folder("paper") / "study"


def pairs() -> tuple[tuple[str, str], ...]:
    """(A, B) of the study: DT over no DT, TD3 over DDPG (the registry's pairs among the
    study's methods), each learner over its yardstick, ego-mix over ego-safe."""
    within = [
        (a, b)
        for axis, better, worse in (("shield", "twin", "snapshot"), ("algo", "td3", "ddpg"))
        for a, b in paired(axis, better, worse)
        if a in STUDY and b in STUDY
    ]
    rules = [(m, y.name) for m in STUDY if (y := yardstick(METHODS[m])) is not None]
    return tuple(within + rules + [("dt-td3-ego-mix", "td3-ego-safe")])


def study_runs(paper: Path | None = None, study: Path | None = None) -> dict:
    """method -> runs of the study: its learners from ``study`` (those without study runs
    left out), the oracle and the yardsticks of :func:`pairs` from the paper's folder."""
    shipped = load_runs(paper or evaluation_folder("paper"))
    found = load_runs(study or study_folder())
    others = {ORACLE} | {b for _, b in pairs() if b not in STUDY}
    return {m: r for m, r in shipped.items() if m in others} | {
        m: found[m] for m in STUDY if m in found
    }


def record_lines(models: Path | None = None) -> list[str]:
    """One row per committed study run: steps, wall time, first step at 95 % validation."""
    folder = models or models_dir()
    out = ["| method | seed | steps | wall [min] | first step at 95 % validation completion |",
           "|---|---|---|---|---|"]  # fmt: skip
    for m in STUDY:
        for path in sorted((folder / m).glob("seed-*.json"), key=lambda p: int(p.stem[5:])):
            run = json.loads(path.read_text()).get("seed_run", {})
            first = run.get("first_step_completion_0.95")
            out.append(f"| `{m}` | {path.stem[5:]} | {run.get('steps', '-')} | "
                       f"{run.get('wall_time_s', float('nan')) / 60:.1f} | "
                       f"{'never' if first is None else first} |")  # fmt: skip
    return out


def blocks(bootstrap: str = "runs") -> dict[str, str]:
    """The README / docs blocks of the study, where its evaluations are committed
    (``bootstrap``: the intervals' resampling, ``runstats.BOOTSTRAPS``)."""
    runs = study_runs()
    if not any(m in runs for m in STUDY):
        return {}
    return {"study-runs": "\n".join(run_table(runs, pairs(), bootstrap)),
            "study-records": "\n".join(record_lines())}  # fmt: skip
