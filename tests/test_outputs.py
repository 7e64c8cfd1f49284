"""Output paths are checked before work, and a late write failure loses nothing."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from skytwin import outputs
from skytwin.jobs.cli import app
from skytwin.outputs import OutputPathError, prepare_dir, prepare_file, write_text


def test_prepare_dir_creates_and_refuses_a_file(tmp_path):
    assert prepare_dir(tmp_path / "a" / "b").is_dir()
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputPathError, match="is an existing file"):
        prepare_dir(tmp_path / "f")


def test_prepare_file_refuses_a_folder_and_a_file_as_folder(tmp_path):
    with pytest.raises(OutputPathError, match="is a folder"):
        prepare_file(tmp_path)
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputPathError, match="existing file"):
        prepare_file(tmp_path / "f" / "x.json")
    assert not (tmp_path / "new" / "x.json").exists()
    prepare_file(tmp_path / "new" / "x.json")
    assert (tmp_path / "new").is_dir() and not (tmp_path / "new" / "x.json").exists()


def test_a_failed_write_keeps_the_text_elsewhere(tmp_path):
    with pytest.raises(OutputPathError, match="the result is kept in") as err:
        write_text(tmp_path / "gone" / "r.json", '{"a": 1}\n')
    kept = str(err.value).rsplit(" ", 1)[-1]
    assert json.loads(Path(kept).read_text()) == {"a": 1}
    Path(kept).unlink()  # the suite leaves nothing in the system temp folder


def test_evaluate_keeps_its_result_when_the_final_write_fails(tmp_path, monkeypatch):
    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outputs.os, "replace", refuse)
    out = tmp_path / "e.json"
    args = ["evaluate", "--method", "scripted", "--seeds", "0:2", "--workers", "1"]
    result = CliRunner().invoke(app, [*args, "--json", str(out)])
    assert result.exit_code == 2
    assert "No space left on device" in result.stderr and "kept in" in result.stderr
    kept = result.stderr.strip().rsplit(" ", 1)[-1]
    data = json.loads(Path(kept).read_text())
    Path(kept).unlink()
    assert data["aggregate"]["missions"] == 2 and data["method"] == "scripted"
    assert "scripted: 2 missions" in result.stdout  # the summary was printed first
