"""Every command x every class of bad input: exit code 2, one line on stderr, no traceback,
and nothing written or lost (issue 14's table)."""

import pytest
from typer.testing import CliRunner

from skytwin.cli import app

RUNNER = CliRunner()
COMMANDS = {
    "train": ["train", "--method", "dt-td3-ego-safe", "--steps", "50"],
    "evaluate": ["evaluate", "--method", "scripted", "--seeds", "0:1", "--workers", "1"],
    "mission": ["mission", "--method", "scripted"],
    "figure": ["figure", "sa_convergence"],
    "reproduce": ["reproduce", "--only", "sa_convergence"],
}
CONFIG_CASES = {  # class -> (extra arguments, message)
    "missing config": (["--config", "{tmp}/missing.toml"], "cannot read it"),
    "config not TOML": (["--config", "{tmp}/bad.toml"], "not valid TOML"),
    "unknown config key": (["--config", "{tmp}/unknown.toml"], "unknown config key"),
    "override not a number": (["--set", "uav.v_max_mps=fast"], "is not a number"),
    "override unknown key": (["--set", "nope.x=1"], "unknown config section"),
    "override without =": (["--set", "uav.v_max_mps"], "expected section.field=value"),
    "override out of range": (["--set", "uav.v_max_mps=-3"], "out of range"),
}
OUT_OPTION = {"train": "--out", "mission": "--out", "figure": "--out", "reproduce": "--out"}
TABLE = [
    *[(cmd, case, *CONFIG_CASES[case]) for cmd in COMMANDS for case in CONFIG_CASES],
    *[(cmd, "output is a file", [OUT_OPTION[cmd], "{tmp}/afile"], "file") for cmd in OUT_OPTION],
    ("evaluate", "output is a folder", ["--json", "{tmp}"], "is a folder"),
    ("evaluate", "output under a file", ["--json", "{tmp}/afile/x.json"], "existing file"),
    ("mission", "output not creatable", ["--out", "/proc/skytwin/nope"], "cannot create"),
    ("evaluate", "bad seeds", ["--seeds", "5:2"], "A:B"),
    ("evaluate", "seeds not numbers", ["--seeds", "a:b"], "A:B"),
    ("train", "unknown method", ["--method", "sac"], "unknown method 'sac'"),
    ("evaluate", "unknown method", ["--method", "sac"], "unknown method 'sac'"),
    ("mission", "unknown method", ["--method", "sac"], "unknown method 'sac'"),
    ("figure", "unknown method", ["--methods", "sac"], "unknown method 'sac'"),
    ("reproduce", "unknown method", ["--methods", "sac"], "unknown method 'sac'"),
    ("train", "not a learned method", ["--method", "scripted"], "needs no training"),
    ("evaluate", "unknown shield", ["--shield", "wall"], "--shield 'wall'"),
    ("evaluate", "unknown backend", ["--backend", "spark"], "backend = 'spark'"),
    ("figure", "unknown backend", ["--backend", "spark"], "backend = 'spark'"),
    ("mission", "unknown shield", ["--shield", "wall"], "--shield 'wall'"),
    ("evaluate", "corrupt policy", ["--method", "dt-td3", "--policy", "{tmp}/bad.pt"], "corrupt"),
    ("mission", "corrupt policy", ["--method", "dt-td3", "--policy", "{tmp}/bad.pt"], "corrupt"),
    ("evaluate", "missing policy", ["--method", "dt-td3", "--policy", "{tmp}/no.pt"], "no such"),
    ("train", "corrupt checkpoint", ["--out", "{tmp}/broken", "--resume"], "corrupt"),
    ("train", "resume nothing", ["--out", "{tmp}/empty", "--resume"], "no such file"),
    ("train", "resume another method", ["--method", "td3-ego-safe", "--out", "{run}", "--resume"],
     "belongs to method 'dt-td3-ego-safe'"),
    ("train", "resume another seed", ["--out", "{run}", "--resume", "--seed", "9"],
     "seed: 0 -> 9"),
    ("train", "resume another config", ["--out", "{run}", "--resume", "--set",
     "uav.v_max_mps=30"], "config.uav.v_max_mps: 40.0 -> 30"),
    ("figure", "unknown figure", [], "unknown"),
]  # fmt: skip


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad")
    (tmp / "bad.toml").write_text("[uav\n")
    (tmp / "unknown.toml").write_text("[uav]\nspeed = 3\n")
    (tmp / "afile").write_text("keep me\n")
    (tmp / "bad.pt").write_bytes(b"PK\x03\x04 not a zip")
    (tmp / "broken").mkdir()
    (tmp / "broken" / "checkpoint.pt").write_bytes(b"\x80\x02truncated")
    (tmp / "empty").mkdir()
    run = tmp / "run"
    args = ["train", "--method", "dt-td3-ego-safe", "--steps", "120", "--out", str(run)]
    result = RUNNER.invoke(app, [*args, "--learning-starts", "60", "--checkpoint-every", "1"])
    assert result.exit_code == 0, result.output
    return tmp, run


def _args(cmd: str, extra: list[str], tmp, run) -> list[str]:
    base = list(COMMANDS[cmd])
    if cmd == "figure" and extra == []:
        base[1] = "no_such_figure"
    for option in ("--method", "--out"):  # the case's value replaces the command's
        if option in extra and option in base:
            i = base.index(option)
            del base[i : i + 2]
    return base + [a.format(tmp=tmp, run=run) for a in extra]


@pytest.mark.parametrize(("cmd", "case", "extra", "message"), TABLE,
                         ids=[f"{r[0]}-{r[1]}" for r in TABLE])  # fmt: skip
def test_bad_input_exits_2_with_one_line(files, cmd, case, extra, message):
    tmp, run = files
    before = sorted(p.name for p in tmp.iterdir())
    result = RUNNER.invoke(app, _args(cmd, extra, tmp, run))
    assert result.exit_code == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert message in lines[0]
    assert "Traceback" not in result.stdout + result.stderr
    assert result.stdout == ""  # no work was done before the error
    assert sorted(p.name for p in tmp.iterdir()) == before
    assert (tmp / "afile").read_text() == "keep me\n"


def test_table_covers_every_command_and_class():
    covered = {(cmd, case) for cmd, case, *_ in TABLE}
    assert {cmd for cmd, _ in covered} == set(COMMANDS)
    assert all((cmd, case) in covered for cmd in COMMANDS for case in CONFIG_CASES)
    assert len(TABLE) >= 60
