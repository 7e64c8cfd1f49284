"""The training loop: resume equivalence, checkpoints, NaN stop, logs, and learning."""

import csv
import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

from skytwin.agents import CheckpointError, TD3Agent, load_checkpoint
from skytwin.agents.logbook import flatten_numeric
from skytwin.config import ConfigError, TD3Config
from skytwin.learning.learner import TrainingDivergedError, to_env_action
from skytwin.learning.loop import RunConfig, evaluate, train
from skytwin.threads import available_cores, set_torch_threads

TD3 = TD3Config(lr=1e-3, buffer_size=5_000, batch_size=32, learning_starts=100, gamma=0.98)
RUN = RunConfig(
    total_steps=300,
    eval_every_steps=150,
    eval_episodes=1,
    checkpoint_every_episodes=1,
    threads=1,
    progress=False,
)


@pytest.fixture(autouse=True)
def _restore_torch_threads():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def _pendulum(steps=50):
    return gym.make("Pendulum-v1", max_episode_steps=steps)


def _agent(td3=TD3, seed=0):
    env = _pendulum()
    return TD3Agent(env.observation_space, env.action_space, td3, "mlp", "cpu", seed=seed)


class CrashAfter(gym.Wrapper):
    """Raises mid-episode after ``n`` steps: a simulated interruption."""

    def __init__(self, env, n):
        super().__init__(env)
        self.n = n

    def step(self, action):
        self.n -= 1
        if self.n < 0:
            raise RuntimeError("simulated crash")
        return self.env.step(action)


class NanRewardAfter(CrashAfter):
    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        self.n -= 1
        return obs, (np.nan if self.n < 0 else reward), term, trunc, info


class InfoAtEnd(gym.Wrapper):
    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        if term or trunc:
            info = {"reward_terms": {"r1": -1.0, "r2": 0.5}, "served": 3, "completed": True}
            info.update(label="text", mission_time_s=None)
        return obs, reward, term, trunc, info


def _weights(agent):
    nets = [agent.actor, agent.critics, agent.actor_target, agent.critic_targets]
    return torch.cat([p.detach().flatten() for n in nets for p in n.parameters()])


def test_an_interrupted_run_resumed_equals_one_run_straight_through(tmp_path):
    straight = _agent()
    a = train(_pendulum, _pendulum, straight, RUN, tmp_path / "a")
    crashed = _agent()
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(lambda: CrashAfter(_pendulum(), 180), _pendulum, crashed, RUN, tmp_path / "b")
    assert load_checkpoint(tmp_path / "b" / "checkpoint.pt")["counters"]["step"] == 150
    resumed = _agent()  # a fresh process: nothing but the checkpoint carries over
    b = train(_pendulum, _pendulum, resumed, RUN, tmp_path / "b", resume=True)
    assert torch.equal(_weights(straight), _weights(resumed))
    assert (a.steps, a.episodes, a.updates, a.evaluations) == (
        b.steps,
        b.episodes,
        b.updates,
        b.evaluations,
    )
    # one update per step after step learning_starts = 100: steps 101..300
    assert a.steps == 300 and a.episodes == 6 and a.updates == 200 and len(a.evaluations) == 2
    with (tmp_path / "b" / "eval.csv").open() as f:
        assert [int(r["step"]) for r in csv.DictReader(f)] == [150, 300]  # the last one too
    assert _rows_but_wall_time(tmp_path / "a") == _rows_but_wall_time(tmp_path / "b")
    assert any((tmp_path / "b" / "tb").iterdir())


def _rows_but_wall_time(run):
    """train.csv's rows without the wall time (the one column a resume cannot repeat)."""
    with (run / "train.csv").open() as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def test_missing_corrupt_or_unfitting_checkpoints_are_clear_errors(tmp_path):
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt.*no such file"):
        train(_pendulum, None, _agent(), RUN, tmp_path / "empty", resume=True)
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "checkpoint.pt").write_bytes(b"\x80\x02garbage")
    with pytest.raises(CheckpointError, match=r"corrupt.*checkpoint\.pt.*corrupt"):
        train(_pendulum, None, _agent(), RUN, corrupt, resume=True)
    short = RunConfig(total_steps=60, checkpoint_every_episodes=1, threads=1, progress=False)
    train(_pendulum, None, _agent(), short, tmp_path / "ok")
    data = (tmp_path / "ok" / "checkpoint.pt").read_bytes()
    (tmp_path / "ok" / "checkpoint.pt").write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(CheckpointError, match="corrupt"):
        train(_pendulum, None, _agent(), short, tmp_path / "ok", resume=True)
    train(_pendulum, None, _agent(), short, tmp_path / "ok2")
    ddpg_like = _agent(TD3Config(**{**vars(TD3), "n_critics": 1}))
    with pytest.raises(CheckpointError, match="does not fit"):
        train(_pendulum, None, ddpg_like, short, tmp_path / "ok2", resume=True)
    with pytest.raises(FileExistsError, match="resume=True"):
        train(_pendulum, None, _agent(), short, tmp_path / "ok2")


def test_a_nan_loss_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path):
    env_fn = lambda: NanRewardAfter(_pendulum(), 150)  # noqa: E731
    with pytest.raises(TrainingDivergedError, match=r"loss is nan.*last good checkpoint"):
        train(env_fn, None, _agent(), RUN, tmp_path)
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    assert state["counters"]["step"] == 150  # written before the first NaN reward
    assert torch.isfinite(_weights_from_state(state)).all()
    assert not (tmp_path / "policy.pt").exists()


def _weights_from_state(state):
    return torch.cat([t.flatten() for t in state["agent"]["actor"].values()])


def test_episode_csv_holds_every_numeric_info_entry_flattened(tmp_path):
    run = RunConfig(total_steps=100, checkpoint_every_episodes=5, threads=1, progress=False)
    train(lambda: InfoAtEnd(_pendulum()), None, _agent(), run, tmp_path)
    with (tmp_path / "train.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["episode"] for r in rows] == ["1", "2"] and rows[1]["step"] == "100"
    assert set(rows[0]) == {
        "episode",
        "step",
        "return",
        "length",
        "updates",
        "reward_terms.r1",
        "reward_terms.r2",
        "served",
        "completed",
        "wall_s",
        "critic_loss",
        "q_mean",
        "actor_loss",
    }
    assert float(rows[0]["reward_terms.r1"]) == -1.0 and float(rows[0]["completed"]) == 1.0
    assert flatten_numeric({"a": {"b": np.float32(2.0), "c": "x"}, "d": np.array(3)}) == {
        "a.b": 2.0,
        "d": 3.0,
    }


def test_run_config_is_validated_and_threads_are_capped():
    with pytest.raises(ConfigError, match="total_steps"):
        RunConfig(total_steps=0)
    with pytest.raises(ConfigError, match="progress"):
        RunConfig(progress="yes")
    with pytest.raises(ConfigError, match="threads"):
        RunConfig(threads=1.5)
    assert set_torch_threads(10**6) == available_cores() == torch.get_num_threads()


def test_actions_map_onto_the_env_bounds():
    space = gym.spaces.Box(np.float32([-2.0, 0.0]), np.float32([2.0, 10.0]), dtype=np.float32)
    np.testing.assert_allclose(to_env_action(np.array([-1.0, 1.0]), space), [-2.0, 10.0])
    np.testing.assert_allclose(to_env_action(np.array([0.0, 0.0]), space), [0.0, 5.0])
    np.testing.assert_allclose(to_env_action(np.array([3.0, -3.0]), space), [2.0, 0.0])


class _RandomAgent:
    def __init__(self, rng):
        self.rng = rng

    def act(self, obs):
        return self.rng.uniform(-1, 1, 1)


def test_td3_learns_pendulum_well_beyond_the_random_policy(tmp_path):
    """At least one of two seeded 3000-step runs beats the random policy by 500.

    One short run is chaotic: another CPU's float rounding gives another training run
    (measured with MKL_CBWR=COMPATIBLE ATEN_CPU_CAPABILITY=default: seed 0 -752 where the
    default code path gives -153, seed 1 -204; random -1094), so the property is stated
    over two seeds; the second trains only when the first falls short.
    """
    td3 = TD3Config(
        lr=1e-3, buffer_size=10_000, batch_size=64, learning_starts=500, gamma=0.98, tau=0.02
    )
    run = RunConfig(
        total_steps=3_000, eval_every_steps=0, eval_episodes=5, threads=1, progress=False
    )
    env = gym.make("Pendulum-v1")
    random_returns = evaluate(_RandomAgent(np.random.default_rng(0)), env, 5, run.eval_seed)
    finals = []
    for seed in (0, 1):
        agent = TD3Agent(env.observation_space, env.action_space, td3, "mlp", "cpu", seed=seed)
        result = train(lambda: gym.make("Pendulum-v1"), lambda: gym.make("Pendulum-v1"), agent,
                       run, tmp_path / f"seed-{seed}")  # fmt: skip
        finals.append(result.final_eval_return)
        if finals[-1] > np.mean(random_returns) + 500:
            break
    print(f"random {np.mean(random_returns):.0f}, TD3 after 3000 steps {finals}")
    assert max(finals) > np.mean(random_returns) + 500


def test_a_teacher_flies_the_first_steps_and_the_actor_the_rest():
    """Before learning_starts the behaviour is the teacher's action plus the exploration
    noise (the noise's standard deviation measured); from then on, the actor's, which
    learning starts by fitting to the teacher."""
    from skytwin.learning.learner import Learner

    class Teacher:
        resets = 0

        def reset(self, env):
            Teacher.resets += 1

        def act(self, obs, env):
            return np.full(1, 0.25)

    td3 = dataclasses.replace(
        TD3, learning_starts=400, exploration_noise=0.1, batch_size=32, clone_updates=500
    )
    env = _pendulum(steps=100)
    learner = Learner(env, _agent(td3), np.random.default_rng(0), teacher=Teacher())
    while learner.step < 400:  # the first reset seeds the env: the same states every run
        learner.episode(seed=1 if learner.step == 0 else None, stop_at=400)
    taught = learner.buffer.actions[:400, 0]
    assert Teacher.resets == 4
    assert abs(taught.mean() - 0.25) < 3 * 0.1 / np.sqrt(len(taught))
    assert 0.09 < taught.std() < 0.11
    obs, _ = env.reset(seed=1)
    learner.agent.cfg = dataclasses.replace(td3, exploration_noise=0.0)
    np.testing.assert_allclose(learner.action(obs), learner.agent.act(obs), atol=1e-6)
    learner.step = 401  # the first update: the actor is cloned from the teacher
    losses = learner.learn()
    assert {"imitation_loss", "critic_loss"} <= set(losses) and "actor_loss" not in losses
    cloned = np.array([learner.agent.act(s) for s in learner.buffer.arrays()["obs"][:400]])
    assert abs(cloned.mean() - 0.25) < 0.03 and cloned.std() < 0.05  # the teacher's 0.25
