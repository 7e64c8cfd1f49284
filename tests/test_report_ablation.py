"""The ablation table against the scripted yardsticks, and the veto diagnosis."""

import json

import numpy as np
import pytest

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


def _runs_file(folder, name, runs):
    """A merged evaluation over runs: seed -> mission times (None: failed)."""
    body = {str(s): {"scenarios": [{**r, "crashes": 0} for r in _rows(t)]} for s, t in runs.items()}
    (folder / "seeds").mkdir(parents=True, exist_ok=True)
    (folder / "seeds" / f"{name}.json").write_text(json.dumps({"runs": body}))


def test_run_table_ranks_by_iqm_and_gives_a_rule_an_interval_over_the_other_runs():
    from skytwin.experiments.hard import run_table

    def runs(*times):
        return [[{**r, "crashes": 0} for r in _rows(t)] for t in times]

    table = run_table(
        {"planner-oracle": runs([50.0, 50.0, 50.0]),
         "fast": runs([50.0, 50.0, 50.0], [50.0, 50.0, 55.0]),  # scores 1 and 1 | 1, 1, 0.91
         "rule": runs([100.0, 100.0, None])},  # 0.5, 0.5, 0 (failed): 3 cut none, IQM = mean
        (("fast", "rule"), ("rule", "fast"), ("fast", "absent")),
    )  # fmt: skip
    assert [line.split(" | ")[0] for line in table[2:4]] == ["| `fast`", "| `rule`"]
    assert "| `rule` | 1 | 0.333 | - |" in table[3] and "67% | 100%" in table[3]
    assert table[4].startswith("| P(`fast` > `rule`) | 2 / 1 | 1.000 | 1.000 .. 1.000 |")
    assert table[5].startswith("| P(`rule` > `fast`) | 1 / 2 | 0.000 |") and len(table) == 6
    assert run_table({"fast": runs([50.0])}, ()) == []  # no oracle, no score


def test_the_study_reads_its_learners_apart_from_the_shipped_runs(tmp_path):
    from skytwin.experiments.study import STUDY, pairs, study_runs

    paper, study = tmp_path / "paper", tmp_path / "study"
    paper.mkdir()
    for name in ("planner-oracle", "scripted-map-narrow", "dt-td3-map-narrow", "td3-map-narrow"):
        _write(paper, name, _rows([50.0, 60.0]))
    _runs_file(study, "dt-td3-map-narrow", {0: [55.0, 60.0], 1: [50.0, None]})
    runs = study_runs(paper, study)
    assert sorted(runs) == ["dt-td3-map-narrow", "planner-oracle", "scripted-map-narrow"]
    assert len(runs["dt-td3-map-narrow"]) == 2  # the study's two runs, not the shipped one
    found = pairs()
    assert ("dt-td3-map-narrow", "td3-map-narrow") in found  # DT over no DT
    assert ("dt-td3-map-narrow", "dt-ddpg-map-narrow") in found  # TD3 over DDPG
    assert ("dt-td3-ego-mix", "scripted-ego-safe") in found  # learner over its yardstick
    assert ("td3-ego-safe", "scripted-ego-safe") in found
    assert all(a in STUDY for a, _ in found) and len(found) == len(set(found))


def test_a_corner_is_every_action_component_saturated():
    from skytwin.experiments.diagnose import CORNER_TOL, _at_corner, diagnose

    a = np.array([[1.0, -1.0, -1.0], [1.0, -1.0, 0.0], [1 - CORNER_TOL / 2, -1.0, 1.0],
                  [1 - 2 * CORNER_TOL, 1.0, 1.0]])  # fmt: skip
    assert _at_corner(a).tolist() == [True, False, True, False]
    # the fixed action (1, -1, 0) never sits at a corner and does not vary
    found = diagnose("scripted-map-narrow", missions=1)
    assert found["corner_share_of_slots"] == 0.0 and found["action_std"] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(
    ("argv", "says"),
    [(["scripted-map-narrow", "x"], "'x'"), (["sac"], "'sac'"),
     (["td3-map-narrow", "1", "/no/such.pt"], "/no/such.pt"),
     (["crashes", "scripted-map-narrow"], "usage"), ([], "usage")],
)  # fmt: skip
def test_diagnose_names_bad_input_and_exits_2(argv, says, capsys):
    from skytwin.experiments.diagnose import main

    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and says in capsys.readouterr().err
