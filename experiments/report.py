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


def main(folder: Path = FIGURES_DIR) -> None:
    """Print every table whose CSV exists in ``folder``."""
    for name, knob in SWEEPS.items():
        path = folder / f"{name}.csv"
        if path.exists():
            print(f"### {name}\n\n{sweep_table(read_csv(path), knob)}\n")
    path = folder / "fig_convergence_summary.csv"
    if path.exists():
        print(f"### fig_convergence\n\n{convergence_table(read_csv(path))}\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else FIGURES_DIR)
