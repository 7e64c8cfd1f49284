"""The claims table (skytwin.experiments.tables.claims): closed-form values on synthetic runs."""

import json

import numpy as np
import pytest

from skytwin.experiments.tables import claims


def test_the_paper_pairs_are_the_four_orderings_of_its_claims():
    assert sorted(claims.claim_pairs()) == sorted([
        ("DT > no DT", "dt-td3", "td3"),
        ("DT > no DT", "dt-ddpg", "ddpg"),
        ("TD3 > DDPG", "dt-td3", "dt-ddpg"),
        ("TD3 > DDPG", "td3", "ddpg"),
    ])  # fmt: skip


def _train(steps):
    return [{"episode": str(i + 1), "step": str(s)} for i, s in enumerate(steps)]


def _evals(episodes, served):
    return [
        {"episode": str(e), "served_mean": str(s)} for e, s in zip(episodes, served, strict=True)
    ]


def test_convergence_is_the_first_validation_at_95_percent_of_the_final():
    train = _train([500 * (i + 1) for i in range(100)])
    evals = _evals([20, 40, 60, 80, 100], [0.0, 2.0, 9.6, 8.0, 10.0])
    assert claims.converged_step(train, evals) == 60 * 500  # 9.6 >= 0.95 * 10
    assert claims.converged_step(train, _evals([20, 40], [0.0, 0.0])) is None  # learned nothing


def test_pairwise_probability_over_runs_in_closed_form():
    assert claims._p_pairs([1.0, 2.0], [2.0, 3.0], lower_is_better=True) == pytest.approx(0.875)
    assert claims._p_pairs([1.0, 2.0], [2.0, 3.0], lower_is_better=False) == pytest.approx(0.125)
    assert claims._p_pairs([None], [1.0], True) is None


def _rows(times, crashes=None):
    crashes = crashes or [0] * len(times)
    return [
        {"scenario": i, "completed": t is not None, "mission_time_s": t, "crashes": c}
        for i, (t, c) in enumerate(zip(times, crashes, strict=True))
    ]


def _write(folder, method, runs):
    folder.mkdir(parents=True, exist_ok=True)
    data = {"method": method, "runs": {str(s): {"scenarios": r} for s, r in enumerate(runs)}}
    (folder / f"{method}.json").write_text(json.dumps(data))


def test_a_method_faster_on_every_city_over_three_runs_holds(tmp_path):
    root = tmp_path / "evaluation"
    (root).mkdir()
    (root / "planner-oracle.json").write_text(json.dumps({"scenarios": _rows([40.0] * 6)}))
    folder = root / "trial"
    _write(folder, "dt-td3", [_rows([50.0] * 6)] * 3)
    _write(folder, "td3", [_rows([60.0] * 5 + [None], [0] * 5 + [1])] * 3)
    got = claims.decide("dt-td3", "td3", folder, tmp_path / "train", np.random.default_rng(0))
    assert got["runs"] == (3, 3) and got["crashed"] == (0, 3)
    assert got["time"]["p"] == 1.0 and claims.verdict(got["time"], got["runs"]) == "holds"
    assert got["safety"]["p"] == pytest.approx(1 - 5 / 12)  # 5 of 6 cities tie (half)
    assert got["convergence"] is None  # no training logs: untestable
    assert claims.verdict(got["time"], (1, 3)) == "one run"
    assert claims.decide("dt-ddpg", "ddpg", folder, tmp_path, np.random.default_rng(0)) is None


def test_the_one_change_table_reads_each_variant_from_its_runs_and_evaluation(tmp_path):
    models, root = tmp_path / "models", tmp_path / "evaluation"
    (models / "dt-td3-veto").mkdir(parents=True)
    (models / "dt-td3-veto" / "seed-0.json").write_text(json.dumps({"updates": 125000}))
    root.mkdir()
    agg = {
        "completion_rate": 0.42, "served_mean": 7.5, "averted_mean": 3.0,
        "crash_free_rate": 1.0, "mission_time_s_mean": 80.0,
    }  # fmt: skip
    (root / "dt-td3-veto.json").write_text(json.dumps({"aggregate": agg}))
    lines = claims.one_change_table(root, models).splitlines()
    veto = next(line for line in lines if line.startswith("| `dt-td3-veto`"))
    assert "| 1 | 125 000 | 42% | 7.50 | 3.0 | 100% | 80.0 |" in veto
    clamp = next(line for line in lines if line.startswith("| `dt-td3-clamp`"))
    assert "not trained yet" in clamp
    assert sum(line.startswith("| `") for line in lines) == 2 * 6  # two bases, five changes
