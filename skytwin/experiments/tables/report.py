"""Markdown tables of the figure CSVs, for ``results/REPORT.md``.

``skytwin report --pages`` refreshes every generated table of the README and of the
documentation site in one call (:func:`fill_pages`: the README's summary, the full
tables of ``docs/results.md``, the method table of ``docs/concepts.md``;
:func:`page_blocks`); ``--readme FILE`` (repeatable) fills the files given
(:func:`fill_markdown`). ``skytwin report [FOLDER]`` prints :func:`tables`: for each
sweep figure, one table (points x methods) of the mean mission time with failures at
the limit, its 95% CI, and the completed / flown missions; the mean over completed
missions only; the convergence summary; and the held-out evaluation table of
``results/evaluation/`` (:func:`evaluation_table`, the README's results table) with the
paper's orderings checked scenario by scenario (:func:`paired_table`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from skytwin.experiments.common import FIGURES_DIR, mean_ci, number, read_csv
from skytwin.experiments.figures import fig_sweeps
from skytwin.experiments.statistics.runstats import scenario_key
from skytwin.methods import DEFAULT_MISSION_METHOD, METHODS, families
from skytwin.methods import paired as method_pairs
from skytwin.paths import models_dir, results_dir

EVALUATION_DIR = results_dir() / "evaluation"
MODELS_DIR = models_dir()
DENSE_DIR = EVALUATION_DIR / "dense"
"""The same held-out cities at obstacle ratio 0.10 (``--obstacle-ratio 0.1``)."""
STRICT_DIR = EVALUATION_DIR / "strict"
SCENES_DIR = EVALUATION_DIR / "scenes"
"""``<scene>/<method>.json``: ``skytwin evaluate --scenes <scene> --gu-seeds 0:20``."""
"""The same cities flown with ``--shield strict`` (unknown cells are obstacles)."""
EVALUATION_ORDER = tuple(name for family in families() for name in family)
"""Every method, grouped by env family with its yardstick (``skytwin.methods.families``)."""

SWEEPS = {sweep.name: sweep.knob for sweep in fig_sweeps.SWEEPS.values()}
"""The sweep figures' CSV stems and their knobs (``fig_sweeps.SWEEPS``)."""


def _fmt(value: str, digits: int = 1) -> str:
    x = number(value)
    return "-" if x != x else f"{x:.{digits}f}"


def sweep_table(rows: list[dict], knob: str) -> str:
    """Points x methods: capped mean +- CI (completed/missions); completed-only mean."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    points = sorted({r[knob] for r in rows}, key=number)
    cell = {(r[knob], r["method"]): r for r in rows}
    lines = [f"| {knob} | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for p in points:
        cells = []
        for m in methods:
            r = cell.get((p, m))
            if r is None:
                cells.append("")
                continue
            cells.append(
                f"{_fmt(r['mission_time_capped_s_mean'])} ± {_fmt(r['mission_time_capped_s_ci95'])}"
                f" ({r['completed']}/{r['missions']}; done-only {_fmt(r['mission_time_s_mean'])}"
                f"; crashed {r['crashed_missions']})"
            )
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def convergence_table(rows: list[dict]) -> str:
    """Per method: episodes, final mean return, episodes to the common threshold."""
    lines = [
        "| group | method | episodes | final return (last 50) | episodes to threshold |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.get('group', '')} | {r['method']} | {r['episodes']} | "
            f"{_fmt(r['final_episode_return_mean'], 2)} ± "
            f"{_fmt(r['final_episode_return_std'], 2)} | {r['episodes_to_threshold'] or 'never'} |"
        )
    return "\n".join(lines)


PAIRS = (*method_pairs("shield", "twin", "snapshot"), *method_pairs("algo", "td3", "ddpg"))
"""(better, worse) orderings the paper claims: DT beats no DT, TD3 beats DDPG; every pair
of learned methods of the registry that differs only there (``skytwin.methods.paired``)."""


def _mean_ci(row: dict, key: str) -> tuple[float, float]:
    ci = number(row[key.replace("_mean", "_ci95")])
    return number(row[key]), (ci if ci == ci else 0.0)


def claims(rows: list[dict], knob: str) -> list[str]:
    """The paper's sweep claims checked point by point on the capped mean mission time.

    For each pair (a, b) of :data:`PAIRS`: at how many points a is faster than b and
    whether the CIs separate, on the capped mean (a failure counts at the limit) and on
    the mean over completed missions, and at how many points a completes more; for each
    method, the change from the first to the last point (the paper: every curve rises).
    """
    key = "mission_time_capped_s_mean"
    cell = {(number(r[knob]), r["method"]): r for r in rows}
    points = sorted({number(r[knob]) for r in rows})
    lines = []
    for a, b in PAIRS:
        if (points[0], a) not in cell or (points[0], b) not in cell:
            continue
        counts = {}
        for name in (key, "mission_time_s_mean"):
            wins = clear = 0
            for p in points:
                (ta, ca), (tb, cb) = (_mean_ci(cell[(p, m)], name) for m in (a, b))
                wins += ta < tb
                clear += ta + ca < tb - cb
            counts[name] = f"{wins}/{len(points)} points ({clear} with CIs apart)"
        gap = [
            number(cell[(p, a)]["completed"]) - number(cell[(p, b)]["completed"]) for p in points
        ]
        more, fewer = sum(g > 0 for g in gap), sum(g < 0 for g in gap)
        lines.append(
            f"{a} faster than {b}: {counts[key]}; completed missions only: "
            f"{counts['mission_time_s_mean']}; completes more at {more}, fewer at {fewer}"
        )
    for m in dict.fromkeys(r["method"] for r in rows):
        first, last = number(cell[(points[0], m)][key]), number(cell[(points[-1], m)][key])
        lines.append(f"{m}: {first:.1f} s at {points[0]:g} -> {last:.1f} s at {points[-1]:g}")
    return lines


def _ratio(rows: list[dict], reference: dict[tuple, float]) -> float:
    """Mean of mission time / reference over the completed missions that have one."""
    pairs = [
        r["mission_time_s"] / reference[scenario_key(r)]
        for r in rows
        if r.get("completed") and reference.get(scenario_key(r))
    ]
    return float(np.mean(pairs)) if pairs else float("nan")


def _training(method: str, models: Path) -> str:
    """Wall time, env steps and updates of the shipped policy's run ('' for none)."""
    path = models / f"{method}.json"
    if not path.exists():
        return ""
    r = json.loads(path.read_text(encoding="utf-8"))
    return f"{r['wall_time_s'] / 60:.0f} min, {r['steps']} steps, {r.get('updates', '?')} upd"


def _runs(folder: Path) -> dict[str, dict]:
    """Every ``<method>.json`` of ``skytwin evaluate --json`` in ``folder``, by method."""
    return {p.stem: json.loads(p.read_text(encoding="utf-8")) for p in folder.glob("*.json")}


def _oracle_times(runs: dict[str, dict]) -> dict[tuple, float]:
    """Scenario -> planner-oracle's mission time, where the oracle completed."""
    return {
        scenario_key(r): r["mission_time_s"]
        for r in runs.get("planner-oracle", {}).get("scenarios", [])
        if r.get("completed")
    }


def evaluation_table(folder: Path = EVALUATION_DIR, models: Path = MODELS_DIR) -> str:
    """The README's table: one row per ``<method>.json`` of ``skytwin evaluate --json``.

    Ratios are per-scenario means over the method's completed missions: mission time
    over the oracle's on the same scenario (where the oracle completed), and over the
    scenario's lower bound (from any JSON that reports ``lower_bound_s``). An energy
    column (the mean ``energy_j`` over every mission, ``skytwin.energy``) appears only
    when some evaluation has it; a file evaluated before it existed shows "-".
    """
    runs = _runs(folder)
    oracle = _oracle_times(runs)
    bound = {
        scenario_key(r): r["lower_bound_s"]
        for run in runs.values()
        for r in run["scenarios"]
        if r.get("lower_bound_s")
    }
    head = (
        "| method | completion | crash-free | mission time [s] (completed) | x oracle "
        "| x bound | GUs served | averted | substituted | crashes (total) | path [m] "
        "| training |"
    )
    energy = any(run["aggregate"].get("energy_j_mean") is not None for run in runs.values())
    if energy:
        head = head.replace(" | training |", " | energy [kJ] | training |")
    lines = [head, "|---" * (13 if energy else 12) + "|"]
    order = [m for m in EVALUATION_ORDER if m in runs] + sorted(set(runs) - set(EVALUATION_ORDER))
    for m in order:
        a, rows = runs[m]["aggregate"], runs[m]["scenarios"]
        t, sub = a.get("mission_time_s_mean"), a.get("substitutions_mean")
        e = a.get("energy_j_mean")
        energy_cell = ("-" if e is None else f"{e / 1e3:.1f}") + " | " if energy else ""
        lines.append(
            f"| `{m}` | {a['completion_rate']:.0%} | {a['crash_free_rate']:.0%} | "
            f"{'-' if t is None else f'{t:.1f}'} | {_fmt(_ratio(rows, oracle), 2)} | "
            f"{_fmt(_ratio(rows, bound), 2)} | {a['served_mean']:.2f} | "
            f"{a['averted_mean']:.1f} | {'-' if sub is None else f'{sub:.1f}'} | "
            f"{a['crashes_total']} | {a['path_length_m_mean']:.0f} | {energy_cell}"
            f"{_training(m, models)} |"
        )
    return "\n".join(lines)


def paired(a_rows: list[dict], b_rows: list[dict]) -> dict:
    """Method a against b on the same held-out scenarios (rows of ``evaluate --json``).

    Returns:
        ``{"both", "a_only", "b_only", "diff_s_mean", "diff_s_ci95", "a_faster",
        "b_faster"}``: scenarios both / only a / only b completed; over those both
        completed, the mean of a's mission time minus b's with its 95% t-interval, and
        how often each was faster (the rest are ties, to the slot).
    """
    b_by = {scenario_key(r): r for r in b_rows}
    both = [(r, b_by[scenario_key(r)]) for r in a_rows if scenario_key(r) in b_by]
    done = [(ra, rb) for ra, rb in both if ra["completed"] and rb["completed"]]
    diffs = [ra["mission_time_s"] - rb["mission_time_s"] for ra, rb in done]
    mean, half, _ = mean_ci(diffs)
    return {
        "both": len(done),
        "a_only": sum(ra["completed"] and not rb["completed"] for ra, rb in both),
        "b_only": sum(rb["completed"] and not ra["completed"] for ra, rb in both),
        "diff_s_mean": mean,
        "diff_s_ci95": half,
        "a_faster": sum(d < -1e-9 for d in diffs),
        "b_faster": sum(d > 1e-9 for d in diffs),
    }


def paired_table(folder: Path = EVALUATION_DIR) -> str:
    """The paper's orderings (:data:`PAIRS`) on the held-out evaluation, scenario by scenario."""
    runs = {p.stem: json.loads(p.read_text(encoding="utf-8")) for p in folder.glob("*.json")}
    lines = [
        "| a vs b | both completed | only a | only b | time a - b [s] (95% CI) "
        "| a faster / b faster |",
        "|---|---|---|---|---|---|",
    ]
    for a, b in PAIRS:
        if a in runs and b in runs:
            r = paired(runs[a]["scenarios"], runs[b]["scenarios"])
            diff = "-" if r["both"] == 0 else f"{r['diff_s_mean']:+.1f} ± {_fmt(r['diff_s_ci95'])}"
            lines.append(
                f"| `{a}` vs `{b}` | {r['both']} | {r['a_only']} | {r['b_only']} | {diff} | "
                f"{r['a_faster']} / {r['b_faster']} |"
            )
    return "\n".join(lines)


def changes_from_paper(name: str) -> str:
    """What a method changes from the paper's method, read off the registry's axes."""
    from skytwin.env.frame import FRAME_WIDTH_RAD
    from skytwin.methods import get_method

    m = get_method(name)
    changes = []
    if m.kind == "scripted":
        what = f"the {m.rule} rule" if m.rule else f"fixed action {m.action}"
        changes.append(f"{what} (no learning)")
    if m.state == "ego":
        changes.append("ego vector state")
    if m.state == "ego-link":
        changes.append("ego vector state with link entries")
    if m.state == "ego-near":
        changes.append("ego vector state with link and near-field entries")
    if m.state == "ego-seen":
        changes.append("ego vector state with link and near-field entries, unseen cells as walls")
    if m.state == "maps-veto":
        changes.append("a cancelled move shown in the state")
    if m.footprint == "disk":
        changes.append("footprint z / cos(beta) (the disk reading)")
    if m.frame == "target":
        changes.append("target-relative heading")
    if m.frame in ("cone", "narrow"):
        width = round(math.degrees(FRAME_WIDTH_RAD[m.frame]))
        changes.append(f"heading within {width} degrees of the target")
    if m.substitute:
        changes.append("substituting shield")
    if m.boundary == "clamp":
        changes.append("clamped band")
    if m.train_obstacle_ratio:
        low, high = m.train_obstacle_ratio
        changes.append(f"trained on obstacle ratios {low}..{high}")
    if m.reward != "paper":
        changes.append(f"{m.reward} reward")
    if m.teacher:
        changes.append(f"first steps taught by the {m.teacher} rule")
    if m.residual:
        changes.append(f"corrects the {m.residual} rule (residual actions)")
    return ", ".join(changes) or "none (the paper's)"


def _nets(method: str, models: Path) -> str:
    """The network preset of the shipped policy ('' for none)."""
    path = models / f"{method}.json"
    if not path.exists():
        return ""
    r = json.loads(path.read_text(encoding="utf-8"))
    return r.get("policy_meta", {}).get("run", {}).get("preset", "")


def _per_mission(rows: list[dict], key: str) -> str:
    values = [r[key] for r in rows if key in r]
    return f"{np.mean(values):.1f}" if values and len(values) == len(rows) else "-"


def ablation_table(folder: Path = EVALUATION_DIR, models: Path = MODELS_DIR) -> str:
    """Every learned and scripted method of ``folder`` against its scripted yardstick.

    Columns: what it changes from the paper, completion, crash-free rate, mission time
    over completed missions, mean ratio to ``planner-oracle`` (same folder), the paired
    difference of mission time to the scripted method of the same env
    (:func:`skytwin.methods.yardstick`, :func:`paired`: mean over the scenarios both
    completed, 95 % t-interval; negative = the method is faster), substitutions per
    mission split by why the move was unsafe (boundary / obstacle), clamps per mission,
    and the shipped policy's updates and training wall time.
    """
    from skytwin.methods import METHODS, yardstick

    runs = _runs(folder)
    oracle = _oracle_times(runs)
    head = (
        "| method | changes from the paper | nets | completion | crash-free | time [s] (completed) "
        "| x oracle | vs scripted: time diff [s] (95% CI; n) | subst. boundary / obstacle "
        "| clamps | training |"
    )
    lines = [head, "|---" * 11 + "|"]
    for m in [m for m in EVALUATION_ORDER if m in runs and METHODS[m].kind != "planner"]:
        a, rows = runs[m]["aggregate"], runs[m]["scenarios"]
        ref = yardstick(METHODS[m])
        vs = "-"
        if METHODS[m].learned and ref is not None and ref.name in runs:
            r = paired(rows, runs[ref.name]["scenarios"])
            if r["both"]:
                vs = f"{r['diff_s_mean']:+.1f} ± {_fmt(r['diff_s_ci95'])} ({r['both']})"
        t = a.get("mission_time_s_mean")
        subst = (
            f"{_per_mission(rows, 'substitutions_boundary')} / "
            f"{_per_mission(rows, 'substitutions_obstacle')}"
        )
        lines.append(
            f"| `{m}` | {changes_from_paper(m)} | {_nets(m, models)} | "
            f"{a['completion_rate']:.0%} | {a['crash_free_rate']:.0%} | "
            f"{'-' if t is None else f'{t:.1f}'} | "
            f"{_fmt(_ratio(rows, oracle), 2)} | {vs} | {subst} | {_per_mission(rows, 'clamps')} "
            f"| {_training(m, models)} |"
        )
    return "\n".join(lines)


def fleet_table(path: Path = FIGURES_DIR / "fig_fleet.csv") -> str:
    """The fleet figure's CSV as a table: shared against private twins per method, K, N."""
    if not path.exists():
        return "(no fig_fleet.csv yet: skytwin figure fleet)"
    rows = read_csv(path)
    by = {(r["method"], r["users"], r["n_uavs"], r["twin"]): r for r in rows}
    head = (
        "| method | K | N | completed (shared / private) | mission time [s], shared | "
        "private | private - shared [s] (95% CI) | crashes (shared / private) | "
        "building cells each UAV knows (shared / private) |"
    )
    lines = [head, "|---" * 9 + "|"]
    for (method, k, n, twin), r in by.items():
        if twin != "shared":
            continue
        p = by.get((method, k, n, "private"), r)
        gap, half = (
            number(p.get("private_minus_shared_s")),
            number(p.get("private_minus_shared_ci95")),
        )
        diff = f"{gap:+.1f} +- {half:.1f}" if p is not r else "-"

        def t(x: dict) -> str:
            return (
                f"{number(x['mission_time_s_mean']):.1f} +- {number(x['mission_time_s_ci95']):.1f}"
            )

        lines.append(
            f"| `{method}` | {k} | {n} | {r['completed']} / {p['completed']} of {r['missions']} | "
            f"{t(r)} | {t(p)} | {diff} | {r['crashes']} / {p['crashes']} | "
            f"{number(r['known_share_per_uav_mean']):.0%} / "
            f"{number(p['known_share_per_uav_mean']):.0%} |"
        )
    return "\n".join(lines)


SUMMARY_METHODS = (
    *(name for name, m in METHODS.items() if m.faithful),
    DEFAULT_MISSION_METHOD,
    "scripted-map-narrow",
    "planner-oracle",
    "planner-twin",
)
"""The README's one table: the paper's four, the default (best DT-assisted) method and
its yardstick (added by :func:`summary_table`), the fastest fixed action of the held-out
evaluation (the clamped-band envs' ``scripted-map-safe``, ``-cone`` and ``-narrow`` tie;
``-narrow`` is the yardstick of the map-state agents closest to the oracle) and the
planners."""


def summary_table(
    methods: tuple[str, ...] = SUMMARY_METHODS,
    folder: Path = EVALUATION_DIR,
    dense: Path = DENSE_DIR,
) -> str:
    """The README's summary: held-out and dense-city results of a few methods.

    One row per method of ``methods`` evaluated in ``folder`` (the default method's
    yardstick follows it): what it is (the registry's help line), completion, mission
    time over completed missions and its ratio to ``planner-oracle``, and completion and
    time on the same cities at obstacle ratio 0.10 (``dense``).
    """
    from skytwin.methods import yardstick

    names = list(dict.fromkeys(methods))
    if DEFAULT_MISSION_METHOD in names:
        ref = yardstick(METHODS[DEFAULT_MISSION_METHOD])
        if ref is not None and ref.name not in names:
            names.insert(names.index(DEFAULT_MISSION_METHOD) + 1, ref.name)
    runs, dense_runs = _runs(folder), _runs(dense) if dense.is_dir() else {}
    oracle = _oracle_times(runs)
    lines = [
        "| method | what it is | completed | mission time [s] | x oracle | GUs served "
        "| dense cities: completed | dense: time [s] |",
        "|---" * 8 + "|",
    ]
    for m in (n for n in names if n in runs):
        a = runs[m]["aggregate"]
        t = a.get("mission_time_s_mean")
        d = dense_runs.get(m, {}).get("aggregate")
        dt = None if d is None else d.get("mission_time_s_mean")
        dense_done = "not flown" if d is None else f"{d['completion_rate']:.0%}"
        lines.append(
            f"| `{m}` | {_md(METHODS[m].description)} | {a['completion_rate']:.0%} | "
            f"{'-' if t is None else f'{t:.1f}'} | {_fmt(_ratio(runs[m]['scenarios'], oracle), 2)} "
            f"| {a['served_mean']:.2f} | {dense_done} | {'-' if dt is None else f'{dt:.1f}'} |"
        )
    return "\n".join(lines)


def _md(text: str) -> str:
    """``text`` for a Markdown table cell (a ``*`` of a name pattern stays a ``*``)."""
    return text.replace("*", "\\*").replace("|", "\\|")


def methods_table() -> str:
    """Every method of the registry (:data:`skytwin.methods.METHODS`) with its axes."""
    lines = [
        "| method | kind | algorithm | shield | state | heading frame | substitution "
        "| band | nets | changes from the paper | what it is |",
        "|---" * 11 + "|",
    ]
    for name, m in METHODS.items():
        learned = m.kind == "learned"
        lines.append(
            f"| `{name}` | {m.kind} | {m.algo or m.planner or '-'} | `{m.shield}` | "
            f"{m.state if m.kind != 'planner' else '-'} | "
            f"{m.frame if m.kind != 'planner' else '-'} | {'yes' if m.substitute else 'no'} | "
            f"{m.boundary} | {m.preset if learned else '-'} | "
            f"{changes_from_paper(name) if m.kind != 'planner' else 'a classical planner'} | "
            f"{_md(m.description)} |"
        )
    return "\n".join(lines)


def tables(folder: Path = FIGURES_DIR) -> str:
    """Every table whose CSV exists in ``folder``, the claim checks and the held-out
    evaluation's tables, as Markdown (what ``skytwin report [FOLDER]`` prints)."""
    out = []
    for name, knob in SWEEPS.items():
        path = folder / f"{name}.csv"
        if path.exists():
            rows = read_csv(path)
            out.append(f"### {name}\n\n{sweep_table(rows, knob)}\n")
            out.append("\n".join(f"- {line}" for line in claims(rows, knob)) + "\n")
    path = folder / "fig_convergence_summary.csv"
    if path.exists():
        out.append(f"### fig_convergence\n\n{convergence_table(read_csv(path))}\n")
    if EVALUATION_DIR.is_dir() and any(EVALUATION_DIR.glob("*.json")):
        out.append(f"### held-out evaluation\n\n{evaluation_table()}\n")
        out.append(f"### held-out pairs\n\n{paired_table()}\n")
        out.append(f"### ablation against the scripted yardsticks\n\n{ablation_table()}\n")
    if DENSE_DIR.is_dir() and any(DENSE_DIR.glob("*.json")):
        out.append(f"### ablation, obstacle ratio 0.10\n\n{ablation_table(DENSE_DIR)}\n")
        out.append(f"### pairs, obstacle ratio 0.10\n\n{paired_table(DENSE_DIR)}\n")
    return "\n".join(out)
