"""The ablation table against the scripted yardsticks, and the veto diagnosis."""

import json

import numpy as np

from skytwin.config import Config
from skytwin.experiments.diagnose import veto_reason
from skytwin.experiments.report import ablation_table, changes_from_paper


def _rows(times, **extra):
    return [
        {"scenario": i, "completed": t is not None, "mission_time_s": t, **extra}
        for i, t in enumerate(times)
    ]


def _write(folder, name, rows):
    agg = {
        "completion_rate": np.mean([r["completed"] for r in rows]),
        "crash_free_rate": 1.0,
        "mission_time_s_mean": float(
            np.mean([r["mission_time_s"] for r in rows if r["completed"]])
        ),
    }
    (folder / f"{name}.json").write_text(json.dumps({"aggregate": agg, "scenarios": rows}))


def test_the_learned_method_is_paired_with_the_scripted_one_of_its_env(tmp_path):
    counts = {"substitutions_boundary": 0, "substitutions_obstacle": 2, "clamps": 30}
    _write(tmp_path, "dt-td3-map-safe", _rows([50.0, 52.0, 54.0, None], **counts))
    _write(tmp_path, "scripted-map-safe", _rows([51.0, 53.0, 56.0, 60.0], **counts))
    _write(tmp_path, "planner-oracle", _rows([50.0, 52.0, 54.0, 55.0]))
    table = ablation_table(tmp_path, models=tmp_path / "no-models")
    row = next(line for line in table.splitlines() if "`dt-td3-map-safe`" in line)
    cells = [c.strip() for c in row.split("|")]
    assert cells[4] == "75%" and cells[6] == "52.0" and cells[7] == "1.00"
    assert cells[8].startswith("-1.3 ± ") and cells[8].endswith("(3)")  # diffs -1, -1, -2
    assert cells[9] == "0.0 / 2.0" and cells[10] == "30.0"
    assert "planner-oracle" not in table


def test_changes_are_read_off_the_registry():
    assert changes_from_paper("dt-td3") == "none (the paper's)"
    assert changes_from_paper("dt-td3-map-safe") == (
        "target-relative heading, substituting shield, clamped band"
    )
    assert changes_from_paper("scripted").startswith("fixed action")


def test_veto_reasons():
    cfg = Config()
    assert veto_reason(np.array([500.0, 500.0, 150.0]), cfg) == "ceiling"
    assert veto_reason(np.array([500.0, 500.0, 5.0]), cfg) == "floor"
    assert veto_reason(np.array([-3.0, 500.0, 50.0]), cfg) == "wall"
    assert veto_reason(np.array([500.0, 500.0, 50.0]), cfg) == "obstacle"


def test_fill_markdown_replaces_only_the_marked_blocks(tmp_path):
    from skytwin.experiments.report import fill_markdown

    page = tmp_path / "R.md"
    page.write_text("a\n<!-- t -->\nold\n<!-- /t -->\nb $1 \\1\n<!-- u -->x<!-- /u -->\n")
    done = fill_markdown(page, {"t": "new | $1 \\1", "missing": "z"})
    assert done == ["t"]
    assert page.read_text() == (
        "a\n<!-- t -->\nnew | $1 \\1\n<!-- /t -->\nb $1 \\1\n<!-- u -->x<!-- /u -->\n"
    )


def test_hard_tables_pair_dt_and_algorithm_siblings_of_the_registry():
    from skytwin.experiments.hard import ALGO_PAIRS, DT_PAIRS, HARD_STATES
    from skytwin.methods import METHODS

    for a, b in DT_PAIRS:
        assert METHODS[a].shield == "twin" and METHODS[b].shield == "snapshot"
        assert METHODS[a].algo == METHODS[b].algo and METHODS[a].state in HARD_STATES
    for a, b in ALGO_PAIRS:
        assert (METHODS[a].algo, METHODS[b].algo) == ("td3", "ddpg")
        assert METHODS[a].shield == METHODS[b].shield and METHODS[b].state in HARD_STATES
    assert ("dt-td3-ego-link", "td3-ego-link") in DT_PAIRS


def test_noisy_pairs_join_each_run_with_its_own_sibling(tmp_path):
    from skytwin.experiments.noisy import pair_lines

    for name, times in (
        ("dt-td3-ego-link-seed0", [50.0, 52.0, None]),
        ("td3-ego-link-seed0", [51.0, 55.0, 60.0]),
        ("dt-td3-ego-link-seed1", [50.0, 50.0, 50.0]),  # no sibling run: no row
        ("dt-td3-ego-link-x", [50.0, 50.0, 50.0]),
    ):
        rows = [{**r, "crashes": 0} for r in _rows(times)]
        (tmp_path / f"{name}.json").write_text(json.dumps({"scenarios": rows}))
    lines = pair_lines(tmp_path)
    assert len(lines) == 3 and "`dt-td3-ego-link-seed0` vs `td3-ego-link-seed0`" in lines[2]
    assert "-33%" in lines[2] and "(2)" in lines[2]  # completion 2/3 vs 3/3; 2 both done
