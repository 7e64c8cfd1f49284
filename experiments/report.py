"""Markdown tables of the figure CSVs, for ``results/REPORT.md``.

``python -m experiments.report [FOLDER]`` prints, for each sweep figure, one table
(points x methods) of the mean mission time with failures at the limit, its 95% CI,
and the completed / flown missions; the mean over completed missions only; and the
convergence summary.
"""

from __future__ import annotations

import sys
from pathlib import Path

from experiments.common import FIGURES_DIR, number, read_csv

SWEEPS = {"fig_datasize": "data_mbit", "fig_users": "users", "fig_obstacles": "obstacle_ratio"}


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
        "| method | episodes | final return (last 50) | episodes to threshold |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['method']} | {r['episodes']} | {_fmt(r['final_episode_return_mean'], 2)} ± "
            f"{_fmt(r['final_episode_return_std'], 2)} | {r['episodes_to_threshold'] or 'never'} |"
        )
    return "\n".join(lines)


PAIRS = (
    ("dt-td3", "td3"),
    ("dt-ddpg", "ddpg"),
    ("td3", "ddpg"),
    ("dt-td3", "dt-ddpg"),
    ("dt-td3-ego", "td3-ego"),
)
"""(better, worse) orderings the paper claims: DT beats no DT, TD3 beats DDPG."""


def _mean_ci(row: dict, key: str) -> tuple[float, float]:
    ci = number(row[key.replace("_mean", "_ci95")])
    return number(row[key]), (ci if ci == ci else 0.0)


def claims(rows: list[dict], knob: str) -> list[str]:
    """The paper's sweep claims checked point by point on the capped mean mission time.

    For each pair (a, b) of :data:`PAIRS`: at how many points a is faster than b and
    whether the CIs separate; for each method, the change from the first to the last
    point (the paper: every curve rises).
    """
    key = "mission_time_capped_s_mean"
    cell = {(number(r[knob]), r["method"]): r for r in rows}
    points = sorted({number(r[knob]) for r in rows})
    lines = []
    for a, b in PAIRS:
        if (points[0], a) not in cell or (points[0], b) not in cell:
            continue
        wins = clear = 0
        for p in points:
            (ta, ca), (tb, cb) = (_mean_ci(cell[(p, m)], key) for m in (a, b))
            wins += ta < tb
            clear += ta + ca < tb - cb
        lines.append(f"{a} faster than {b}: {wins}/{len(points)} points ({clear} with CIs apart)")
    for m in dict.fromkeys(r["method"] for r in rows):
        first, last = number(cell[(points[0], m)][key]), number(cell[(points[-1], m)][key])
        lines.append(f"{m}: {first:.1f} s at {points[0]:g} -> {last:.1f} s at {points[-1]:g}")
    return lines


def main(folder: Path = FIGURES_DIR) -> None:
    """Print every table whose CSV exists in ``folder``, and the claim checks."""
    for name, knob in SWEEPS.items():
        path = folder / f"{name}.csv"
        if path.exists():
            rows = read_csv(path)
            print(f"### {name}\n\n{sweep_table(rows, knob)}\n")
            print("\n".join(f"- {line}" for line in claims(rows, knob)) + "\n")
    path = folder / "fig_convergence_summary.csv"
    if path.exists():
        print(f"### fig_convergence\n\n{convergence_table(read_csv(path))}\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else FIGURES_DIR)
