"""Behaviour unchanged: every committed held-out evaluation flies the same again.

``results/evaluation/<method>.json`` holds each method's 100 held-out scenarios as
they were flown when the result was committed. Refactoring must not change a number:
here scenario 0 of each is flown again and compared field by field, discrete fields
exactly and floats within ``recheck.REL_TOL`` (1e-6 relative: another CPU's float
rounding, not behaviour; see ``skytwin.experiments.diagnostics.recheck``). The full 100-scenario
check is ``skytwin recheck``.
"""

import json
from pathlib import Path

import pytest

from skytwin.experiments.diagnostics.recheck import compare_evaluation, describe, fly_again

RESULTS = sorted((Path(__file__).parents[1] / "results" / "evaluation").glob("*.json"))


@pytest.mark.parametrize("path", RESULTS, ids=[p.stem for p in RESULTS])
def test_scenario_0_flies_as_committed(path: Path):
    saved = json.loads(path.read_text(encoding="utf-8"))
    now = fly_again(saved, [0])
    assert now["shield"] == saved.get("shield", now["shield"])  # older files lack it
    result = compare_evaluation(now, saved, full=False)
    assert result["within_tolerance"], describe(path.stem, result)


def test_there_is_a_committed_result_per_method_with_a_shipped_policy():
    from skytwin.methods import LEARNED, METHODS

    shipped = {m for m in LEARNED if METHODS[m].default_policy_path.exists()}
    waiting = {m for m in LEARNED if METHODS[m].one_change or "energy" in METHODS[m].tags}
    assert set(LEARNED) - waiting <= shipped  # only variants and the energy learners wait
    assert {p.stem for p in RESULTS} >= shipped
