"""The unbeaten-reference measure (experiments.diagnostics.unbeaten) on hand-made evaluations."""

import json

from skytwin.config import Config, to_dict
from skytwin.experiments.diagnostics.unbeaten import measure, report_lines, world_key


def _rows(times):
    """Scenario rows: a time completes the city, None fails it; the bound is 40 s."""
    return [
        {"scenario": i, "seed": 10**6 + i, "completed": t is not None, "mission_time_s": t,
         "lower_bound_s": 40.0}
        for i, t in enumerate(times)
    ]  # fmt: skip


def _write(path, method, times, changes=None, runs=False):
    cfg = to_dict(Config().override(changes or {}))
    body = {"runs": {"0": {"scenarios": _rows(times)}}} if runs else {"scenarios": _rows(times)}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"method": method, "config": cfg} | body))


def test_counts_margins_and_misses(tmp_path):
    _write(tmp_path / "planner-oracle.json", "planner-oracle", [50.0, 60.0, None])
    _write(tmp_path / "a.json", "a", [49.0, 60.0, 70.0], {"uav.boundary": "clamp"})
    _write(tmp_path / "study" / "b.json", "b", [55.0, 52.0, None], runs=True)
    _write(tmp_path / "noisy" / "c.json", "c", [1.0, 1.0, 1.0], {"sensing.model": "isac"})
    (tmp_path / "notes.json").write_text("[]")  # not an evaluation: skipped
    suites, unmatched = measure(tmp_path)
    (suite,) = suites
    assert suite.cities == 3
    assert suite.bound_ratio == (50.0 / 40.0 + 60.0 / 40.0) / 2  # completed cities only
    assert suite.comparisons == 4  # a: 2, b: 2 (the failed city is no comparison)
    assert suite.beaten == 2  # a on city 0 (1 s), b on city 1 (8 s)
    assert suite.worst[:3] == (8.0, (1, 10**6 + 1), "b")
    assert suite.misses == {(2, 10**6 + 2): {"a"}}
    assert unmatched == 3  # the noisy world has no reference
    assert measure(tmp_path, tolerance_s=1.0)[0][0].beaten == 1
    assert "1 cities missed" in report_lines(suites, unmatched)[-1]


def test_the_world_ignores_the_band_rule_and_fills_missing_keys():
    full = to_dict(Config())
    old = {k: v for k, v in full.items() if k != "sensing"}  # an older file's config
    assert world_key(old) == world_key(full)
    assert world_key(to_dict(Config().override({"uav.boundary": "clamp"}))) == world_key(full)
    assert world_key(to_dict(Config().override({"mission.data_mbit": 50.0}))) != world_key(full)
    assert world_key(to_dict(Config().override({"fleet.n_uavs": 3}))) != world_key(full)


def test_the_committed_evaluations_beat_the_reference_by_at_most_half_a_second():
    """Over every committed evaluation the reference completes every city that any method
    completes, and no mission beats it by more than 0.5 s (issue 35; a slot is 1.2 s, so
    none beats it at all: the last one, a noise-trained run on noisy paper city 7, was
    mended by flying the noisy reference's candidates in their own shield modes)."""
    suites, _ = measure()
    assert suites and all(not s.misses for s in suites), [s.misses for s in suites]
    assert max(s.largest_margin_s for s in suites) <= 0.5
