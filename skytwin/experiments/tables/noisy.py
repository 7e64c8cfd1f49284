"""The noisy-twin tables (issue 23): methods flown with noisy echoes, DT against no DT.

From the committed evaluations ``results/evaluation/noisy/<suite>/<method>.json``
(``skytwin evaluate --method M --suite S --set sensing.model=isac``; nothing is flown
here): completion, crash-free share, mission time, spurious vetoes and the twin map's
precision and recall per method, and for each DT pair the paired differences over the
cities both flew: completion and crash-free share (a percentile bootstrap over cities,
scipy) and mission time over the cities both completed (:func:`report.paired`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.stats import bootstrap

from skytwin.experiments.tables.hard import DT_PAIRS
from skytwin.experiments.tables.report import EVALUATION_DIR, paired

NOISY_DIR = EVALUATION_DIR / "noisy"


def _rows(folder: Path) -> dict[str, list[dict]]:
    return {p.stem: json.loads(p.read_text())["scenarios"] for p in sorted(folder.glob("*.json"))}


def _mean(rows: list[dict], key: str, digits: int = 3) -> str:
    """The mean of ``key`` over the rows that have it ("-": none has; fleets record none)."""
    values = [r[key] for r in rows if r.get(key) is not None]
    return f"{np.mean(values):.{digits}f}" if values else "-"


def table_lines(folder: Path) -> list[str]:
    """One row per method: completion, crash-free, time, spurious vetoes, map quality."""
    out = ["| method | cities | completed | crash-free | time [s] (completed) | spurious vetoes "
           "| map precision | map recall |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for m, rows in _rows(folder).items():
        done = [r["mission_time_s"] for r in rows if r["completed"]]
        crash_free = np.mean([r["crashes"] == 0 for r in rows])
        t = f"{np.mean(done):.1f}" if done else "-"
        out.append(
            f"| `{m}` | {len(rows)} | {len(done) / len(rows):.0%} | {crash_free:.0%} | {t} | "
            f"{_mean(rows, 'spurious_vetoes', 1)} | {_mean(rows, 'map_precision')} | "
            f"{_mean(rows, 'map_recall')} |"
        )
    return out


def share_difference(a: list[bool], b: list[bool], seed: int = 0) -> tuple[float, float, float]:
    """Mean of a - b over paired cities and its 95 % percentile bootstrap interval."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if np.all(d == d[0]):
        return float(d[0]), float(d[0]), float(d[0])
    res = bootstrap((d,), np.mean, method="percentile", random_state=seed, n_resamples=10_000)
    return float(d.mean()), float(res.confidence_interval.low), float(res.confidence_interval.high)


def _pairs_in(rows: dict[str, list[dict]]) -> list[tuple[str, str]]:
    """The DT pairs among a folder's files: ``a`` with ``b`` and ``a<tag>`` with ``b<tag>``
    (``-seed1``: the runs of a training over seeds, each its own file)."""
    found = []
    for a, b in DT_PAIRS:
        for name in rows:
            tag = name[len(a) :] if name.startswith(a) else None
            if tag is not None and (tag == "" or tag.startswith("-")) and b + tag in rows:
                found.append((name, b + tag))
    return found


def pair_lines(folder: Path) -> list[str]:
    """DT minus no DT, paired city by city: completion, crash-free share, time."""
    out = ["| DT vs no DT | cities | completion diff (95% CI) | crash-free diff (95% CI) "
           "| time diff [s] (95% CI; both completed) |", "|---|---|---|---|---|"]  # fmt: skip
    rows = _rows(folder)
    for a, b in _pairs_in(rows):
        ra, rb = rows[a], rows[b]
        comp = share_difference([r["completed"] for r in ra], [r["completed"] for r in rb])
        safe = share_difference([r["crashes"] == 0 for r in ra], [r["crashes"] == 0 for r in rb])
        p = paired(ra, rb)
        t = f"{p['diff_s_mean']:+.1f} ± {p['diff_s_ci95']:.1f} ({p['both']})"
        out.append(
            f"| `{a}` vs `{b}` | {len(ra)} | {comp[0]:+.0%} ({comp[1]:+.0%} .. {comp[2]:+.0%}) | "
            f"{safe[0]:+.0%} ({safe[1]:+.0%} .. {safe[2]:+.0%}) | {t} |"
        )
    return out


def blocks() -> dict[str, str]:
    """README / docs blocks ``noisy-<folder>`` and, where a DT pair was flown,
    ``noisy-pairs-<folder>`` (a folder per suite, ``fleet`` for the fleet runs)."""
    out = {}
    for folder in sorted(p for p in NOISY_DIR.glob("*") if p.is_dir()):
        out[f"noisy-{folder.name}"] = "\n".join(table_lines(folder))
        pairs = pair_lines(folder)
        if len(pairs) > 2:
            out[f"noisy-pairs-{folder.name}"] = "\n".join(pairs)
    return out
