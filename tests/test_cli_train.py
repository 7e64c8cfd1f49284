"""`skytwin train`: a short run writes a loadable policy and logs; --resume continues it."""

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from skytwin.agents.policies import load_agent_policy
from skytwin.jobs.cli import app

RUNNER = CliRunner()
SHORT = "[slot]\nmax_slots = 20\n"


def _train(out, config, steps, *extra):
    args = ["train", "--method", "dt-td3-ego", "--steps", str(steps), "--out", str(out)]
    args += ["--config", str(config), "--learning-starts", "30", "--buffer-size", "500"]
    args += ["--batch-size", "16"]
    args += ["--eval-every", "2", "--checkpoint-every", "1", *extra]
    return RUNNER.invoke(app, args)


def _rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def _strict_json(text):
    """json.loads that refuses NaN and +-Infinity (not JSON; JavaScript rejects them)."""

    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def test_the_record_is_valid_json_before_any_validation(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    result = _train(tmp_path / "run", config, 40, "--eval-every", "100")
    assert result.exit_code == 0, result.output
    record = _strict_json((tmp_path / "run" / "policy.json").read_text())
    assert record["best_validation"] is None


def test_a_run_stops_at_its_step_budget_mid_episode(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    result = _train(tmp_path / "run", config, 50)
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert record["steps"] == 50 and record["episodes"] == 3  # 20 + 20 + a cut 10
    assert record["stopped_by"] == "steps" and result.stdout.startswith("trained dt-td3-ego: 50")
    rows = _rows(tmp_path / "run" / "train.csv")
    assert [int(r["length"]) for r in rows] == [20, 20, 10]
    assert rows[-1]["slots"] == "10.0" and float(rows[-1]["completed"]) == 0.0


def test_train_then_resume(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    out = tmp_path / "run"
    first = _train(out, config, 80)
    assert first.exit_code == 0, first.output
    for name in ("policy.pt", "policy.json", "train.csv", "eval.csv", "checkpoint.pt"):
        assert (out / name).exists(), name
    assert list((out / "tb").iterdir()), "no TensorBoard events"
    record = json.loads((out / "policy.json").read_text())
    assert record["steps"] == 80 and record["episodes"] == 4  # 20-slot episodes
    assert record["seed"] == 0 and record["config"]["slot"]["max_slots"] == 20
    assert record["updates"] == 80 - 30  # one update per step after learning_starts (one loop)
    policy = load_agent_policy(out / "policy.pt")
    obs = np.zeros(policy.obs_shape, np.float32)
    assert policy.act(obs).shape == (3,)
    rows = _rows(out / "train.csv")
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4]
    assert all(int(r["length"]) == 20 for r in rows)
    assert {"episode_return", "gus_served", "crashes", "completed"} <= set(rows[0])

    again = _train(out, config, 120, "--resume")
    assert again.exit_code == 0, again.output
    record2 = json.loads((out / "policy.json").read_text())
    assert record2["steps"] == 120 and record2["episodes"] == 6
    assert record2["updates"] == record["updates"] + 40
    assert [int(r["episode"]) for r in _rows(out / "train.csv")] == [1, 2, 3, 4, 5, 6]
    assert record2["wall_time_s"] >= record["wall_time_s"]

    # selection flies both policies on validation cities; shipping follows its choice
    from skytwin.config import load_config
    from skytwin.learning.shipping import select_policy, ship_run

    selection = select_policy("dt-td3-ego", out, cities=2, workers=1, cfg=load_config(config))
    assert set(selection["candidates"]) == {"policy.pt", "policy_last.pt"}
    assert all(a["missions"] == 2 for a in selection["candidates"].values())
    assert json.loads((out / "selection.json").read_text()) == selection
    (out / "selection.json").write_text(json.dumps({"chosen": "policy_last.pt"}))
    shipped = ship_run("my-method", out, tmp_path / "models", tmp_path / "logs")
    models = tmp_path / "models"
    assert (models / "my-method.pt").read_bytes() == (out / "policy_last.pt").read_bytes()
    assert len(_rows(tmp_path / "logs" / "my-method.csv")) == 6
    assert (tmp_path / "logs" / "my-method_eval.csv").exists()
    assert shipped["steps"] == 120 and shipped["finished"] is True
    assert shipped["selection"] == {"chosen": "policy_last.pt"}
    assert json.loads((models / "my-method.json").read_text()) == shipped
    from skytwin.learning.learner import TrainingError

    with pytest.raises(TrainingError, match="already shipped"):  # a shipped model stays
        ship_run("my-method", out, models, tmp_path / "logs")
    ship_run("my-method", out, models, tmp_path / "logs", overwrite=True)


def test_train_refuses_to_overwrite_and_bad_input(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    out = tmp_path / "run"
    (out).mkdir()
    (out / "checkpoint.pt").write_bytes(b"x")
    clash = _train(out, config, 20)
    assert clash.exit_code == 2 and "--resume" in clash.output
    broken = _train(out, config, 20, "--resume")
    assert broken.exit_code == 2 and "cannot resume" in broken.output
    missing = _train(tmp_path / "none", config, 20, "--resume")
    assert missing.exit_code == 2 and "no such file" in missing.output
    planner = RUNNER.invoke(app, ["train", "--method", "planner-oracle"])
    assert planner.exit_code == 2 and "planner" in planner.output
    unknown = RUNNER.invoke(app, ["train", "--method", "sac"])
    assert unknown.exit_code == 2 and "unknown method 'sac'" in unknown.output


def test_resume_with_changes_allowed_is_recorded(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    assert _train(tmp_path / "run", config, 40).exit_code == 0
    refused = _train(tmp_path / "run", config, 60, "--resume", "--set", "uav.v_max_mps=30")
    assert refused.exit_code == 2 and "uav.v_max_mps: 40.0 -> 30" in refused.stderr
    allowed = _train(
        tmp_path / "run", config, 60, "--resume", "--set", "uav.v_max_mps=30", "--allow-changes"
    )
    assert allowed.exit_code == 0, allowed.output
    record = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert record["resumed_with_changes"] == ["config.uav.v_max_mps: 40.0 -> 30"]
    assert record["config"]["uav"]["v_max_mps"] == 30 and record["steps"] == 60


def test_an_interrupted_run_checkpoints_and_says_how_to_go_on(tmp_path, monkeypatch):
    from skytwin.learning import method_run as training

    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    calls = {"n": 0}
    advance = training._MethodRun.advance

    def stop_in_third(self):
        calls["n"] += 1
        if calls["n"] == 3:
            self.learner.step += 7  # a part of an episode flown since the last checkpoint
            raise KeyboardInterrupt
        return advance(self)

    monkeypatch.setattr(training._MethodRun, "advance", stop_in_third)
    result = _train(tmp_path / "run", config, 200, "--checkpoint-every", "100")
    assert result.exit_code == 130
    run = tmp_path / "run"
    assert f"checkpoint {run / 'checkpoint.pt'} (step 47)" in result.stderr
    assert f"--out {run} --steps 200 --resume" in result.stderr  # as printed, it goes on
    monkeypatch.setattr(training._MethodRun, "advance", advance)
    resumed = _train(run, config, 80, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert json.loads((run / "policy.json").read_text())["steps"] == 80


def test_a_run_that_would_take_no_update_is_refused_and_leaves_no_folder(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    none = _train(tmp_path / "none", config, 20, "--learning-starts", "30")
    assert none.exit_code == 2 and "would take no update" in none.output
    assert not (tmp_path / "none").exists()


def test_resume_below_the_runs_step_is_refused(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    assert _train(tmp_path / "run", config, 80).exit_code == 0
    below = _train(tmp_path / "run", config, 40, "--resume")
    assert below.exit_code == 2 and "already at step 80" in below.output


def test_a_second_training_into_a_locked_folder_refuses_naming_the_first(tmp_path):
    import os
    import subprocess

    from skytwin.agents.logbook import LOCK, RunLock, RunLockedError

    run = tmp_path / "run"
    run.mkdir()
    sleeper = subprocess.Popen(["sleep", "30"])
    try:
        (run / LOCK).write_text(f"{sleeper.pid}\n")
        config = tmp_path / "short.toml"
        config.write_text(SHORT)
        busy = _train(run, config, 80)
        assert busy.exit_code == 2 and f"process {sleeper.pid}" in busy.output
    finally:
        sleeper.kill()
        sleeper.wait()
    with RunLock(run):  # the owner is gone: the stale lock is taken over
        assert (run / LOCK).read_text().strip() == str(os.getpid())
        with pytest.raises(RunLockedError), RunLock(run):
            pass
    assert not (run / LOCK).exists()


@pytest.mark.parametrize(("eval_every", "validation"), [
    (100, "no validation ran (best_validation null: policy.pt is the last policy)"),
    (1, "best validation 0% completed"),
])  # fmt: skip
def test_a_run_stopped_by_its_time_cap_says_so_and_how_to_go_on(
    tmp_path, monkeypatch, eval_every, validation
):
    from types import SimpleNamespace

    from skytwin.learning import driver

    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    clock = iter(range(0, 10**6, 30))  # every look at the clock: 30 s later
    monkeypatch.setattr(driver, "time", SimpleNamespace(monotonic=lambda: next(clock)))
    run = tmp_path / "run"
    capped = _train(run, config, 60, "--max-minutes", "1", "--eval-every", str(eval_every))
    assert capped.exit_code == 0, capped.output
    line = capped.stdout.strip()
    assert len(line.splitlines()) == 1 and not line.startswith("trained")
    assert "stopped by --max-minutes after 20 of 60 steps (33.3 %), 1 episodes" in line
    assert f"; {validation};" in line
    resume = f"skytwin train --method dt-td3-ego --out {run} --steps 60 --resume"
    assert f"resume with: {resume} (the cap counts the whole run" in line
    record = json.loads((run / "policy.json").read_text())
    assert record["stopped_by"] == "max_minutes" and record["steps"] == 20
    assert (record["best_validation"] is None) == (eval_every == 100)
    monkeypatch.undo()
    resumed = _train(run, config, 60, "--resume")  # as printed: no cap
    assert resumed.exit_code == 0, resumed.output
    record = json.loads((run / "policy.json").read_text())
    assert record["stopped_by"] == "steps" and record["steps"] == 60


def _progress(step, learning_starts=30, refill_until=0):
    from types import SimpleNamespace

    from skytwin.learning.driver import Progress

    learner = SimpleNamespace(step=step, refill_until=refill_until)
    run = SimpleNamespace(
        learner=learner,
        warmup_steps=learning_starts,
        schedule=SimpleNamespace(steps=1000, progress=True),
    )
    return Progress(run), learner


def test_the_training_bar_times_only_updating_steps_and_shows_return_and_validation():
    progress, learner = _progress(0)
    warm_up = progress.bar
    assert warm_up.desc.startswith("warm-up") and progress.validation == "none yet"
    learner.step = 20
    progress.episode(20, -3.25)
    assert progress.bar is warm_up and "return -3.2, validation none yet" in warm_up.postfix
    learner.step = 40  # the updates began in this episode: a fresh bar from here on
    progress.episode(20, 7.0)
    bar = progress.bar
    assert bar is not warm_up and warm_up.disable  # closed
    assert bar.desc.startswith("training") and bar.initial == bar.n == 40
    assert bar.format_dict["elapsed"] < 5  # its rate counts no warm-up second
    progress.validated("30% completed")
    learner.step = 60
    progress.episode(20, 9.5)
    assert progress.bar is bar and bar.postfix == "return 9.5, validation 30% completed"
    progress.close()


def test_a_resumed_run_refilling_its_buffer_warms_up_first():
    progress, learner = _progress(500, refill_until=1500)
    assert progress.warming
    progress.close()
    progress, _ = _progress(500)  # buffer kept: it updates from the first step
    assert not progress.warming and progress.bar.desc.startswith("training")
    progress.close()


@pytest.mark.parametrize("minutes", [0.5, 60.0])
def test_validation_by_wall_time_comes_once_an_interval_with_its_steps_and_time(
    tmp_path, monkeypatch, minutes
):
    from types import SimpleNamespace

    from skytwin.learning import driver

    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    clock = iter(range(0, 10**6, 7))  # every look at the clock: 7 s later
    monkeypatch.setattr(driver, "time", SimpleNamespace(monotonic=lambda: next(clock)))
    run = tmp_path / "run"
    extra = ("--eval-every", "1", "--eval-every-minutes", str(minutes))
    result = _train(run, config, 200, *extra)  # 10 episodes of 20 slots
    assert result.exit_code == 0, result.output
    rows = _rows(run / "eval.csv")
    train = {r["episode"]: r for r in _rows(run / "train.csv")}
    assert len(train) == 10
    last = rows[-1]  # a run validated by time validates where it ends too
    assert (last["episode"], last["step"]) == ("10", "200")
    if minutes == 60.0:  # the run takes minutes of the fake clock, not an hour
        assert len(rows) == 1  # and --eval-every 1 is replaced, not added to
        return
    intervals = [int(float(r["wall_s"]) // 30) for r in rows[:-1]]
    assert 2 <= len(rows) < 10 and intervals == sorted(set(intervals))
    for r in rows:  # each at the env steps and time of the episode it followed
        assert r["step"] == train[r["episode"]]["step"]
        assert float(r["wall_s"]) >= float(train[r["episode"]]["wall_s"])
    assert json.loads((run / "policy.json").read_text())["run"]["eval_every_minutes"] == 0.5
