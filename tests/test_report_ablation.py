"""The ablation table against the scripted yardsticks, the tables over training runs, and the
veto diagnosis."""

import json

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.experiments.diagnostics.diagnose import veto_reason
from skytwin.experiments.tables.report import ablation_table, changes_from_paper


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
    from skytwin.experiments.tables.pages import fill_markdown

    page = tmp_path / "R.md"
    page.write_text("a\n<!-- t -->\nold\n<!-- /t -->\nb $1 \\1\n<!-- u -->x<!-- /u -->\n")
    done = fill_markdown(page, {"t": "new | $1 \\1", "missing": "z"})
    assert done == ["t"]
    assert page.read_text() == (
        "a\n<!-- t -->\nnew | $1 \\1\n<!-- /t -->\nb $1 \\1\n<!-- u -->x<!-- /u -->\n"
    )


def test_hard_tables_pair_dt_and_algorithm_siblings_of_the_registry():
    from skytwin.experiments.tables.hard import ALGO_PAIRS, DT_PAIRS, HARD_STATES
    from skytwin.methods import METHODS

    for a, b in DT_PAIRS:
        assert METHODS[a].shield == "twin" and METHODS[b].shield == "snapshot"
        assert METHODS[a].algo == METHODS[b].algo and METHODS[a].state in HARD_STATES
    for a, b in ALGO_PAIRS:
        assert (METHODS[a].algo, METHODS[b].algo) == ("td3", "ddpg")
        assert METHODS[a].shield == METHODS[b].shield and METHODS[b].state in HARD_STATES
    assert ("dt-td3-ego-link", "td3-ego-link") in DT_PAIRS


def test_noisy_pairs_join_each_run_with_its_own_sibling(tmp_path):
    from skytwin.experiments.tables.noisy import pair_lines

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


def _runs(*times, order=slice(None)):
    """Runs of scenario rows (no crash) from mission times, each run's rows in ``order``."""
    return [[{**r, "crashes": 0} for r in _rows(t)][order] for t in times]


def test_run_table_ranks_by_the_mean_score_and_gives_a_rule_an_interval_over_the_other_runs():
    from skytwin.experiments.tables.hard import run_table

    table = run_table(
        {"planner-oracle": _runs([50.0, 50.0, 50.0]),
         "fast": _runs([50.0, 50.0, 50.0], [50.0, 50.0, 55.0]),  # scores 1 and 1 | 1, 1, 0.91
         "rule": _runs([100.0, 100.0, None])},  # 0.5, 0.5, 0 (failed): 3 cut none, IQM = mean
        (("fast", "rule"), ("rule", "fast"), ("fast", "absent")),
    )  # fmt: skip
    assert [line.split(" | ")[0] for line in table[2:4]] == ["| `fast`", "| `rule`"]
    assert "| `fast` | 2 | 0.985 | 1.000 |" in table[2]  # mean (5 + 50 / 55) / 6; IQM 1
    assert "| `rule` | 1 | 0.333 | 0.333 | - |" in table[3] and "67% | 100%" in table[3]
    assert table[4].startswith("| P(`fast` > `rule`) | 2 / 1 | | 1.000 | 1.000 .. 1.000 |")
    assert table[5].startswith("| P(`rule` > `fast`) | 1 / 2 | | 0.000 |") and len(table) == 6
    assert run_table({"fast": _runs([50.0])}, ()) == []  # no oracle, no score


def test_run_stats_ranks_a_rule_that_fails_a_quarter_below_one_that_never_fails():
    from skytwin.experiments.tables.hard import run_stats

    rows = run_stats(
        {"planner-oracle": _runs([45.0] * 4),
         "glide": _runs([45.0, 45.0, 45.0, None]),  # scores 1, 1, 1, 0: IQM 1, mean 0.75
         "steady": _runs([50.0] * 4)},  # 0.9 on every city
        (),
    )  # fmt: skip
    assert [r["name"] for r in rows] == ["steady", "glide"]
    assert (rows[1]["value"], rows[1]["mean"]) == pytest.approx((1.0, 0.75))
    assert (rows[0]["value"], rows[0]["mean"]) == pytest.approx((0.9, 0.9))
    assert rows[1]["completed"] == (0.75, 0.75) and rows[1]["crash_free"] == (1.0, 1.0)


def test_run_stats_pairs_cities_by_scenario_id_not_position():
    from skytwin.experiments.tables.hard import run_stats

    oracle = [40.0, 80.0, 40.0, 80.0]
    rows = run_stats(
        {"planner-oracle": _runs(oracle),
         "shuffled": _runs(oracle, oracle, order=slice(None, None, -1)),  # as fast, reversed
         "in-order": _runs(oracle)},
        (("shuffled", "in-order"),),
    )  # fmt: skip
    by_name = {r.get("name"): r for r in rows if r["kind"] == "method"}
    # by id every score is 1; by position the reversed run would score 0.5, 2, 0.5, 2
    assert by_name["shuffled"]["value"] == by_name["shuffled"]["mean"] == pytest.approx(1.0)
    assert rows[-1]["kind"] == "pair" and rows[-1]["value"] == pytest.approx(0.5)  # all ties
    other = [{**r, "scenario": r["scenario"] + 2} for r in _runs(oracle)[0]]  # ids 2 .. 5
    with pytest.raises(ValueError, match=r"other run 0: its scenarios are not the oracle's"):
        run_stats({"planner-oracle": _runs(oracle), "other": [other]}, ())


def test_load_runs_skips_what_is_not_an_evaluation(tmp_path):
    from skytwin.experiments.figures.fig_card import load_runs

    _write(tmp_path, "planner-oracle", _rows([50.0, 60.0]))
    (tmp_path / "notes.json").write_text(json.dumps({"note": "a stray file"}))
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "broken.json").write_text("{")
    _runs_file(tmp_path, "td3-ego-link", {0: [55.0, 60.0], 3: [50.0, None]})
    (tmp_path / "seeds" / "summary.json").write_text(json.dumps({"scenarios": []}))
    runs = load_runs(tmp_path)
    assert sorted(runs) == ["planner-oracle", "td3-ego-link"]
    assert len(runs["td3-ego-link"]) == 2 and runs["planner-oracle"][0][1]["mission_time_s"] == 60


def test_fig_runs_shows_completion_and_crash_free_beside_the_iqm(tmp_path, monkeypatch):
    import csv

    # study and hard bind fig_card.evaluation_folder when first imported: import them
    # before the patch, or they keep the patched one for every later test of this worker
    from skytwin.experiments.figures import fig_card, fig_runs
    from skytwin.experiments.tables import hard, study  # noqa: F401
    from skytwin.suites import load_suite

    _write(tmp_path, "planner-oracle", _rows([45.0] * 4))
    rule = [{**r, "crashes": int(r["mission_time_s"] is None)} for r in _rows([45.0] * 3 + [None])]
    _write(tmp_path, "scripted-ego-glide", rule)  # IQM 1, mean 0.75, one crash
    _runs_file(tmp_path, "dt-td3-ego-link", {0: [50.0] * 4, 1: [50.0, 50.0, 50.0, None]})
    _runs_file(tmp_path, "td3-ego-link", {0: [60.0] * 4, 1: [60.0] * 4})
    monkeypatch.setattr(fig_card, "evaluation_folder", lambda suite: tmp_path)
    rows = fig_runs.run(load_suite("regulated-heavy").config, tmp_path / "fig")
    with (tmp_path / "fig" / "fig_runs.csv").open() as f:
        table = list(csv.DictReader(f))
    methods = [r for r in table if r["kind"] == "method"]
    assert [r["name"] for r in methods] == ["dt-td3-ego-link", "scripted-ego-glide", "td3-ego-link"]
    glide = methods[1]
    assert float(glide["value"]) == pytest.approx(1.0) and float(glide["mean"]) == 0.75
    assert float(glide["completed_min"]) == float(glide["crash_free_max"]) == 0.75
    dt = methods[0]  # runs complete 100 % and 75 %; mean (4 + 3) * 0.9 / 8
    assert (float(dt["completed_min"]), float(dt["completed_max"])) == (0.75, 1.0)
    assert float(dt["mean"]) == pytest.approx(7 * 0.9 / 8)
    pair = next(r for r in table if r["kind"] == "pair")
    assert pair["name"] == "dt-td3-ego-link > td3-ego-link" and pair["completed_min"] == ""
    assert fig_runs.plot(rows, tmp_path / "fig").is_file()


def test_the_study_reads_its_learners_apart_from_the_shipped_runs(tmp_path):
    from skytwin.experiments.tables.study import STUDY, pairs, study_runs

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
    from skytwin.experiments.diagnostics.diagnose import CORNER_TOL, _at_corner, diagnose

    a = np.array([[1.0, -1.0, -1.0], [1.0, -1.0, 0.0], [1 - CORNER_TOL / 2, -1.0, 1.0],
                  [1 - 2 * CORNER_TOL, 1.0, 1.0]])  # fmt: skip
    assert _at_corner(a).tolist() == [True, False, True, False]
    # the fixed action (1, -1, 0) never sits at a corner and does not vary
    found = diagnose("scripted-map-narrow", missions=1)
    assert found["corner_share_of_slots"] == 0.0 and found["action_std"] == [0.0, 0.0, 0.0]
