"""Fly every committed held-out evaluation again and compare it with what was committed.

``skytwin recheck [--seeds 0:100] [--folder DIR]`` (:func:`recheck`): for each
``<folder>/<method>.json`` the method is flown again on the same scenarios with the
evaluation's saved config (one process, one torch thread; ``--folder
results/evaluation/regulated-heavy`` for a suite's) and its aggregate and every
per-scenario row are compared with the committed ones (the keys both have).

How numbers are compared (:func:`field_differences`): discrete fields (integers,
booleans, strings, None: slots, GUs served, crashes, averted moves, completion)
exactly; floats (return, path length, mission time) within a relative tolerance, NaN
equal to NaN:

- learned methods :data:`REL_TOL_LEARNED` = 1e-2. A policy network's float32 arithmetic
  rounds differently on another CPU (MKL / oneDNN / ATen pick other kernels: AVX-512,
  AVX2, plain x86-64, arm64), about 1e-7 relative per action; the closed loop of a
  deterministic policy over up to 500 slots amplifies it. Measured with
  ``ATEN_CPU_CAPABILITY=default MKL_CBWR=COMPATIBLE DNNL_MAX_CPU_ISA=SSE41`` against
  the committed numbers: 6e-9 to 2.6e-7 for most policies, 9.2e-4 (return) and 1.8e-4
  (path, 2.7 m of 15.6 km) for ``dt-td3``, which wanders for 500 slots; every discrete
  field equal. 1e-2 leaves a tenfold margin; a change of behaviour shows in the
  discrete fields, which stay exact.
- planners and scripted methods :data:`REL_TOL` = 1e-9 (no network; only numpy's
  summation order may differ between CPUs).

A difference within the tolerance is reported but is not a failure.

Prints one line per method (equal / within tolerance / DIFFERENT, with the fields and
scenarios that differ and the largest relative difference) and, last, a JSON object
``{method: {"aggregate_equal", "scenarios_equal", "within_tolerance", "differences"}}``.
Exit code 0 when every difference is a float within tolerance, 1 otherwise, 2 when the
folder holds no evaluation (an installed skytwin has none: pass ``--folder``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

REL_TOL = 1e-9
"""Relative tolerance of a float field of a planner or scripted method."""
REL_TOL_LEARNED = 1e-2
"""Relative tolerance of a float field of a learned method (see the module docstring)."""
ABS_TOL = 1e-9
"""Absolute tolerance, for floats that are zero or nearly so."""


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def value_difference(now: Any, saved: Any) -> float | None:
    """How two committed values differ: 0.0 when equal, None for a discrete difference.

    Two numbers of which at least one is a float compare as floats (their relative
    difference; NaN equals NaN, a NaN against a number is discrete); anything else
    (integers, booleans, strings, None) compares exactly.
    """
    if not (_number(now) and _number(saved) and float in (type(now), type(saved))):
        same_kind = isinstance(now, bool) == isinstance(saved, bool)
        return 0.0 if same_kind and now == saved else None
    a, b = float(now), float(saved)
    if math.isnan(a) or math.isnan(b):
        return 0.0 if math.isnan(a) and math.isnan(b) else None
    return 0.0 if a == b else abs(a - b) / max(abs(a), abs(b))


def field_differences(now: dict, saved: dict) -> dict[str, dict]:
    """The fields of ``now`` whose value differs in ``saved`` (keys both have).

    Returns:
        ``{field: {"now", "saved", "relative"}}``: ``relative`` the relative difference of
        two floats (None for a discrete difference); empty when all are equal.
    """
    out = {}
    for key, value in now.items():
        if key not in saved:
            continue
        rel = value_difference(value, saved[key])
        if rel != 0.0:
            out[key] = {"now": value, "saved": saved[key], "relative": rel}
    return out


def within_tolerance(differences: dict[str, dict], rel_tol: float = REL_TOL) -> bool:
    """True when every difference is a float within ``rel_tol`` (or :data:`ABS_TOL`)."""
    for d in differences.values():
        if d["relative"] is None:
            return False
        if d["relative"] > rel_tol and abs(float(d["now"]) - float(d["saved"])) > ABS_TOL:
            return False
    return True


def tolerance_of(method: str) -> float:
    """The relative float tolerance of ``method``'s evaluations (learned or not)."""
    from skytwin.methods import get_method

    return REL_TOL_LEARNED if get_method(method).learned else REL_TOL


def compare_evaluation(now: dict, saved: dict, full: bool) -> dict[str, Any]:
    """The differences between a flown evaluation and the committed one.

    Args:
        now: the evaluation flown again.
        saved: the committed evaluation (its ``method`` sets the tolerance).
        full: whether every committed scenario was flown (else the aggregate is skipped).
    """
    rel_tol = tolerance_of(saved["method"])
    rows = {}
    for n, s in zip(now["scenarios"], saved["scenarios"], strict=False):
        diff = field_differences(n, s)
        if diff:
            rows[str(n.get("scenario", len(rows)))] = diff
    agg = field_differences(now["aggregate"], saved["aggregate"]) if full else {}
    ok = within_tolerance(agg, rel_tol) and all(within_tolerance(d, rel_tol) for d in rows.values())
    return {
        "aggregate_equal": not agg,
        "scenarios_equal": not rows,
        "within_tolerance": ok,
        "rel_tol": rel_tol,
        "differences": {"aggregate": agg, "scenarios": rows},
    }


def describe(name: str, result: dict) -> str:
    """One line: the method, and what differs by how much."""
    if result["aggregate_equal"] and result["scenarios_equal"]:
        return f"{name}: equal"
    diffs = result["differences"]
    fields = sorted({f for d in diffs["scenarios"].values() for f in d} | set(diffs["aggregate"]))
    rels = [
        d["relative"]
        for block in (diffs["aggregate"], *diffs["scenarios"].values())
        for d in block.values()
    ]
    worst = "a discrete change" if None in rels else f"largest relative {max(rels):.1e}"
    verdict = "within tolerance" if result["within_tolerance"] else "DIFFERENT"
    scen = ", ".join(list(diffs["scenarios"])[:8]) + (" ..." if len(diffs["scenarios"]) > 8 else "")
    return (
        f"{name}: {verdict} ({worst}; fields {', '.join(fields)}; "
        f"scenarios {scen or '-'}{'; aggregate' if diffs['aggregate'] else ''})"
    )


def fly_again(saved: dict, indices) -> dict:
    """Fly a committed evaluation's method again on ``indices`` with its saved config
    (a suite's evaluation carries its suite's config and seed block)."""
    from skytwin.config import from_dict
    from skytwin.evaluate import evaluate

    cfg = from_dict(saved["config"]) if saved.get("config") else None
    return evaluate(saved["method"], cfg, indices=indices, workers=1, lower_bound=False)


def recheck(folder: Path, seeds: range) -> dict[str, dict]:
    """method -> :func:`compare_evaluation` of its committed evaluation flown again."""
    out = {}
    for path in sorted(folder.glob("*.json")):
        saved = json.loads(path.read_text(encoding="utf-8"))
        now = fly_again(saved, seeds)
        full = len(seeds) == len(saved["scenarios"])
        out[path.stem] = compare_evaluation(now, saved, full)
        print(describe(path.stem, out[path.stem]), flush=True)
    return out
