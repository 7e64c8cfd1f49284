"""The report commands (``skytwin.jobs.cli_reports``): report, unbeaten, recheck, hard,
study and diagnose; their help, a run of the cheap ones, and bad input: exit code 2, one
line on stderr, no traceback, nothing printed on stdout."""

import json

import pytest
from typer.testing import CliRunner

from skytwin.jobs.cli import app

RUNNER = CliRunner()
NEW = ("report", "unbeaten", "recheck", "hard", "study", "diagnose")


@pytest.mark.parametrize("command", NEW)
def test_each_command_has_help(command):
    result = RUNNER.invoke(app, [command, "--help"])
    assert result.exit_code == 0, result.output
    assert f" {command} [OPTIONS]" in result.stdout and "Traceback" not in result.output


def test_the_top_help_keeps_its_order_and_gains_the_report_commands():
    result = RUNNER.invoke(app, ["--help"])
    assert result.exit_code == 0, result.output
    listed = [line.split()[0] for line in result.stdout.split("Commands:")[1].splitlines() if line]
    at = listed.index("reproduce")
    assert tuple(listed[at + 1 : at + 1 + len(NEW)]) == NEW
    assert listed[: at + 1] == ["version", "schedule", "train", "evaluate", "mission", "view",
                                "suites", "methods", "figure", "reproduce"]  # fmt: skip


def test_bootstrap_help_names_every_bootstrap():
    from skytwin.experiments.statistics.runstats import BOOTSTRAPS

    for command in ("hard", "study"):
        text = RUNNER.invoke(app, [command, "--help"]).stdout
        assert all(b in text for b in BOOTSTRAPS), text


BAD = [
    (["report", "{tmp}/none"], "FOLDER '{tmp}/none' is not a folder"),
    (["report", "--pages", "{tmp}"], "FOLDER and --pages: give one"),
    (["report", "--readme", "{tmp}/none.md"], "--readme '{tmp}/none.md' is not a file"),
    (["unbeaten", "--root", "{tmp}/none"], "--root '{tmp}/none' is not a folder"),
    (["unbeaten", "--tolerance", "-1"], "--tolerance -1.0: a number of seconds >= 0"),
    (["recheck", "--folder", "{tmp}"], "holds no evaluation"),
    (["recheck", "--seeds", "5:2"], "--seeds '5:2' must be A:B"),
    (["hard", "--suite", "nope"], "--suite 'nope': no evaluations in"),
    (["hard", "--bootstrap", "iid"], "--bootstrap 'iid': one of runs, stratified"),
    (["study", "--bootstrap", "iid"], "--bootstrap 'iid': one of runs, stratified"),
    (["diagnose", "scripted-map-narrow", "x"], "N (cities to fly) must be a positive integer"),
    (["diagnose", "scripted-map-narrow", "0"], "got '0'"),
    (["diagnose", "sac"], "unknown method 'sac'"),
    (["diagnose", "td3-map-narrow", "1", "/no/such.pt"], "/no/such.pt"),
    (["diagnose", "scripted-map-narrow", "1", "x.pt"], "flies no policy file"),
    (["diagnose", "scripted-map-narrow", "--crashes", "5:2"], "--crashes '5:2'"),
    (["diagnose", "scripted-map-narrow", "3", "--crashes", "0:1"], "give no N or POLICY"),
    (["diagnose", "scripted-map-narrow", "--set", "nope.x=1"], "unknown config section"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a[:2]) for a, _ in BAD])
def test_bad_input_exits_2_with_one_line(tmp_path, args, message):
    result = RUNNER.invoke(app, [a.format(tmp=tmp_path) for a in args])
    assert result.exit_code == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert message.format(tmp=tmp_path) in lines[0]
    assert "Traceback" not in result.output and result.stdout == ""


def test_unbeaten_prints_the_table_of_another_folder(tmp_path):
    from skytwin.config import Config, to_dict

    cfg = to_dict(Config())
    for method, times in (("planner-oracle", [50.0, None]), ("a", [49.0, 60.0])):
        rows = [{"scenario": i, "seed": i, "completed": t is not None, "mission_time_s": t}
                for i, t in enumerate(times)]  # fmt: skip
        body = {"method": method, "config": cfg, "scenarios": rows}
        (tmp_path / f"{method}.json").write_text(json.dumps(body))
    result = RUNNER.invoke(app, ["unbeaten", "--root", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "total: 1 of 1 comparisons beaten, largest margin +1.0 s, 1 cities missed" in (
        result.stdout
    )
    lenient = RUNNER.invoke(app, ["unbeaten", "--root", str(tmp_path), "--tolerance", "2"])
    assert "total: 0 of 1 comparisons beaten" in lenient.stdout, lenient.output


def test_report_fills_the_blocks_of_a_given_page(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# x\n\n<!-- methods -->\nstale\n<!-- /methods -->\n", encoding="utf-8")
    result = RUNNER.invoke(app, ["report", "--readme", str(page)])
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == f"{page}: filled methods"
    assert "stale" not in page.read_text(encoding="utf-8")
    assert "| `dt-td3` |" in page.read_text(encoding="utf-8")


def test_report_prints_a_folders_sweep_tables(tmp_path):
    from skytwin.experiments.tables.report import tables

    result = RUNNER.invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == tables(tmp_path).strip()


def test_hard_prints_the_suites_tables():
    from skytwin.experiments.figures.fig_card import evaluation_folder
    from skytwin.experiments.tables.hard import tables

    folder = evaluation_folder("regulated-heavy")
    if not folder.is_dir():
        pytest.skip("no committed regulated-heavy evaluations")
    result = RUNNER.invoke(app, ["hard"])
    assert result.exit_code == 0, result.output
    assert result.stdout == tables(folder) and result.stdout.startswith("| method |")
