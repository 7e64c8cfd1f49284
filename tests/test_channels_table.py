"""The two-channel table of a scene (skytwin.experiments.tables.channels) on hand-made files."""

import json

import pytest

from skytwin.experiments.tables import channels


def _write(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    scenarios = [
        {"scenario": "city", "gu_seed": g, "completed": t is not None, "mission_time_s": t or 600.0}
        for g, t in rows
    ]
    path.write_text(json.dumps({"method": path.stem, "scenarios": scenarios}))


def test_each_method_is_scored_against_its_own_worlds_reference_on_the_traced_draws(tmp_path):
    traced = tmp_path / channels.TRACED
    _write(tmp_path / "planner-oracle.json", [(0, 50.0), (1, 50.0), (2, 40.0)])
    _write(traced / "planner-oracle.json", [(0, 60.0), (1, 80.0)])
    _write(tmp_path / "fast.json", [(0, 100.0), (1, 50.0), (2, 10.0)])  # draw 2: not traced
    _write(traced / "fast.json", [(1, None), (0, 60.0)])
    _write(tmp_path / "slow.json", [(0, 200.0), (1, 100.0), (2, 80.0)])
    _write(traced / "slow.json", [(0, 120.0), (1, 160.0)])
    found = channels.compare(tmp_path)
    assert set(found) == {"fast", "slow"}  # the reference is the yardstick, not a row
    assert found["fast"]["model"]["score"] == pytest.approx((0.5 + 1.0) / 2)
    assert found["fast"]["traced"] == pytest.approx(
        {"completed": 0.5, "time_s": 60.0, "score": (1.0 + 0.0) / 2}
    )
    assert found["slow"]["traced"]["score"] == pytest.approx(0.5)
    text = "\n".join(channels.lines(tmp_path))
    assert "| `fast` | 100% | 75.0 | 0.750 | 1 | 50% | 60.0 | 0.500 | 1 |" in text
    assert "Spearman's rho 1.00" in text


def test_without_traced_flights_the_table_says_so(tmp_path):
    assert "not flown" in channels.lines(tmp_path)[-1]
