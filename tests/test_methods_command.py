"""`skytwin methods`: every registered method with its kind, tags, axes and shipped runs."""

import json

from typer.testing import CliRunner

from skytwin.jobs.cli import app
from skytwin.methods import DEFAULT_MISSION_METHOD, METHODS, MODELS_DIR, TAGS

RUNNER = CliRunner()


def _json(*args: str) -> dict:
    result = RUNNER.invoke(app, ["methods", "--json", *args])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_the_table_lists_every_registered_method_once():
    result = RUNNER.invoke(app, ["methods"])
    assert result.exit_code == 0, result.output
    rows = [line.split("│")[1].strip() for line in result.stdout.splitlines() if "│" in line]
    assert sorted(rows) == sorted(METHODS)  # one row each: the method column, unwrapped
    assert list(_json()) == list(METHODS)  # registry order, each once


def test_tag_paper_lists_exactly_the_papers_four():
    assert list(_json("--tag", "paper")) == ["dt-td3", "td3", "dt-ddpg", "ddpg"]
    table = RUNNER.invoke(app, ["methods", "--tag", "paper"])
    assert table.exit_code == 0 and "dt-td3-ego" not in table.stdout, table.output


def test_the_tags_come_from_the_registry():
    rows = _json()
    assert all(set(row["tags"]) <= set(TAGS) for row in rows.values())
    assert [n for n, r in rows.items() if "recommended" in r["tags"]] == [DEFAULT_MISSION_METHOD]
    assert {n for n, r in rows.items() if "planner" in r["tags"]} == {
        n for n, m in METHODS.items() if m.kind == "planner"
    }
    one_change = {n for n, r in rows.items() if "one-change" in r["tags"]}
    assert one_change == {n for n, m in METHODS.items() if m.one_change}
    yardsticks = {n for n, r in rows.items() if "yardstick" in r["tags"]}
    assert yardsticks == {n for n, m in METHODS.items() if m.kind == "scripted" and not m.rule}
    for name in ("dt-td3", "td3-map-narrow", "planner-oracle"):
        assert rows[name]["kind"] == METHODS[name].kind
        assert rows[name]["shield"] == METHODS[name].shield


def test_a_bad_tag_exits_2_naming_the_value_and_the_allowed_tags():
    result = RUNNER.invoke(app, ["methods", "--tag", "fastest"])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "'fastest'" in result.output, result.output
    assert all(tag in result.output for tag in TAGS), result.output
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_the_shipped_runs_match_the_files_on_disk():
    rows = _json()
    for name, row in rows.items():
        assert row["shipped"] == (MODELS_DIR / f"{name}.pt").is_file(), name
        assert row["runs"] == len(list((MODELS_DIR / name).glob("seed-*.pt"))), name
    assert rows[DEFAULT_MISSION_METHOD]["shipped"]  # the default flies a shipped policy
    assert any(row["runs"] > 1 for row in rows.values())  # some methods ship several runs
