"""Is the reference unbeaten? Every committed mission against ``planner-oracle`` on its city.

The full-knowledge reference (:class:`skytwin.planning.policy.OraclePlanner`) is the
yardstick of every "x oracle" ratio, so no method should complete a city faster than it
does, nor complete a city it fails (issue 35, item 1). This module measures that over
the committed per-city evaluations (``results/evaluation/**.json``; nothing is flown):

- a *city* is a scenario row (``scenario``, ``seed``) under a *world*: the evaluation's
  config without what only the method chooses (``uav.boundary``, the learning sections;
  a fleet of several UAVs is another world),
  with the defaults filled in for the keys older files lack; a method's mission is
  compared with the reference's mission on the same city of the same world;
- a *comparison* is one completed mission of another method on a city the reference
  completed; it *beats* the reference when it is faster by more than ``tolerance_s``;
- a *miss* is a city the reference fails that some other method completes;
- the reference's own mean time / ``lower_bound_s`` (the bound, where the file has it);
- missions whose world has no reference evaluation (the noisy-sensing runs, until the
  reference is evaluated there) are counted, not compared.

Per-run files (``{"runs": {seed: {"scenarios": ...}}}``, the study and seed folders)
count every run's missions. ``skytwin unbeaten [--root DIR] [--tolerance S]`` prints
:func:`report_lines`: the table per suite folder (the folder of the reference's file)
and the total.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from skytwin.config import from_dict, to_dict
from skytwin.paths import results_dir

REFERENCE = "planner-oracle"
WORLD_SECTIONS = (
    "area", "city", "uav", "slot", "radio", "mission", "scheduler", "sensing", "energy", "fleet",
)  # fmt: skip
"""The config sections that decide a city and its missions (the learning ones do not)."""
METHOD_KEYS = (("uav", "boundary"),)
"""World keys a method sets for itself (``Method.config``): not part of the city."""


@dataclass(frozen=True)
class Mission:
    """One mission of one evaluation file: where, who, and how it ended."""

    world: str
    city: tuple
    method: str
    source: str
    completed: bool
    time_s: float | None
    bound_s: float | None = None


@dataclass
class Suite:
    """The comparisons on the cities of one reference file (see the module docstring)."""

    folder: str
    cities: int = 0
    comparisons: int = 0
    beaten: int = 0
    worst: tuple | None = None
    """(margin_s, city, method, method's time_s, reference's time_s) of the largest margin."""
    misses: dict = field(default_factory=dict)
    """City -> the methods that complete it where the reference fails."""
    bound_ratios: list = field(default_factory=list)
    """The reference's time / the lower bound, on each city it completes with a bound."""

    @property
    def bound_ratio(self) -> float | None:
        """The mean of :attr:`bound_ratios` (None without any)."""
        return sum(self.bound_ratios) / len(self.bound_ratios) if self.bound_ratios else None

    @property
    def largest_margin_s(self) -> float:
        """The most any completed mission beats the reference by [s] (<= 0: unbeaten)."""
        return self.worst[0] if self.worst else float("-inf")


def world_key(config: dict) -> str:
    """The world of an evaluation's config (module docstring), as a canonical string."""
    full = to_dict(from_dict(config))
    world = {s: dict(full[s]) for s in WORLD_SECTIONS}
    for section, key in METHOD_KEYS:
        world[section].pop(key, None)
    return json.dumps(world, sort_keys=True)


def _scenario_lists(data: dict) -> Iterator[tuple[str, list]]:
    """(run label, scenario rows) of one evaluation file: one run, or one per seed run."""
    if "scenarios" in data:
        yield "", data["scenarios"]
    for seed, run in (data.get("runs") or {}).items():
        yield f"seed-{seed}", run.get("scenarios", [])


def load_missions(path: Path, root: Path) -> list[Mission]:
    """Every mission of the evaluation file ``path`` ([] for a file that is not one)."""
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or "config" not in data or "method" not in data:
        return []
    world = world_key(data["config"])
    name = str(path.relative_to(root))
    out = []
    for run, rows in _scenario_lists(data):
        for row in rows:
            done = bool(row.get("completed"))
            out.append(
                Mission(
                    world,
                    (row.get("scenario"), row.get("seed")),
                    data["method"],
                    f"{name}:{run}" if run else name,
                    done,
                    row.get("mission_time_s") if done else None,
                    row.get("lower_bound_s"),
                )
            )
    return out


def measure(root: Path | None = None, tolerance_s: float = 0.0) -> tuple[list[Suite], int]:
    """The suites' comparisons over every evaluation under ``root``, and the unmatched count.

    Args:
        root: the evaluations folder (default ``results/evaluation``).
        tolerance_s: a mission beats the reference when faster by more than this [s].

    Returns:
        (one :class:`Suite` per reference file, sorted by folder; the number of
        missions of other methods whose city has no reference mission).
    """
    root = Path(root) if root is not None else results_dir() / "evaluation"
    missions = [m for p in sorted(root.rglob("*.json")) for m in load_missions(p, root)]
    refs = {(m.world, m.city): m for m in missions if m.method == REFERENCE}
    suites: dict[str, Suite] = {}
    for m in refs.values():
        suite = suites.setdefault(str(Path(m.source).parent), Suite(str(Path(m.source).parent)))
        suite.cities += 1
        if m.completed and m.bound_s:
            suite.bound_ratios.append(m.time_s / m.bound_s)
    unmatched = 0
    for m in missions:
        ref = refs.get((m.world, m.city))
        if m.method == REFERENCE:
            continue
        if ref is None:
            unmatched += 1
        elif m.completed:
            _compare(suites[str(Path(ref.source).parent)], m, ref, tolerance_s)
    return sorted(suites.values(), key=lambda s: s.folder), unmatched


def _compare(suite: Suite, m: Mission, ref: Mission, tolerance_s: float) -> None:
    """Count one completed mission ``m`` against the reference's ``ref`` on its city."""
    if not ref.completed:
        suite.misses.setdefault(m.city, set()).add(m.method)
        return
    suite.comparisons += 1
    margin = ref.time_s - m.time_s
    suite.beaten += margin > tolerance_s
    if suite.worst is None or margin > suite.worst[0]:
        suite.worst = (margin, m.city, m.method, m.time_s, ref.time_s)


def _city(city: tuple) -> str:
    """A held-out city by its index, a scenario file's by its name and GU draw."""
    scenario, seed = city
    return str(scenario) if isinstance(scenario, int) else f"{scenario}#{seed}"


def report_lines(suites: list[Suite], unmatched: int) -> list[str]:
    """The table ``skytwin unbeaten`` prints: one line per suite folder, then the total."""
    lines = ["suite folder | cities | / bound | comparisons | beaten | largest margin | misses"]
    for s in suites:
        worst = "-"
        if s.worst:
            margin, city, method, t, ref_t = s.worst
            worst = f"{margin:+.1f} s ({method}, city {_city(city)}: {t:.1f} vs {ref_t:.1f} s)"
        misses = ", ".join(f"{_city(c)} ({len(ms)})" for c, ms in sorted(s.misses.items(), key=str))
        ratio = f"{s.bound_ratio:.3f}" if s.bound_ratio is not None else "-"
        lines.append(
            f"{s.folder} | {s.cities} | {ratio} | {s.comparisons} | {s.beaten} | {worst} | "
            f"{misses or '-'}"
        )
    total = sum(s.comparisons for s in suites), sum(s.beaten for s in suites)
    largest = max((s.largest_margin_s for s in suites), default=float("-inf"))
    n_miss = sum(len(s.misses) for s in suites)
    lines.append(
        f"total: {total[1]} of {total[0]} comparisons beaten, largest margin {largest:+.1f} s, "
        f"{n_miss} cities missed; {unmatched} missions without a reference on their city"
    )
    return lines
