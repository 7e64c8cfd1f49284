"""Training on N envs at once (``skytwin train --envs N``, issue 36 item 4).

One env keeps today's run: the update schedule as a ratio (``utd``) is the
``train_freq`` rule, so ``--utd 1`` and ``--utd 0.5`` give the runs of the default and of
``--train-freq 2``, and the record is as before. On N envs the learner stores exactly the
transitions of the missions that flew (not the reset step after an end), counts N env
steps a vector step, takes N x utd updates, and a resumed run continues.
"""

import csv
import math
from fractions import Fraction

import numpy as np
import pytest
import torch
from gymnasium.vector import VectorWrapper

from skytwin.agents import TD3Agent
from skytwin.config import Config, TD3Config
from skytwin.env.factory import make_env, make_vec_env
from skytwin.learning.learner import Learner, updates_due
from skytwin.learning.method_run import train_method
from skytwin.learning.spec import RunSpec
from skytwin.methods import get_method

N = 4


def _quick() -> Config:
    """Short missions (15 slots, 3 GUs), so that a few vector steps go through resets."""
    return Config().override({"mission.n_users": 3, "mission.data_mbit": 2.0, "slot.max_slots": 15})


def _spec(**changes) -> RunSpec:
    small = {"buffer_size": 3000, "learning_starts": 40, "batch_size": 16, "eval_every": 1000}
    small |= {"preset": "mlp"}
    return RunSpec(**({"steps": 160, "checkpoint_every": 2} | small | changes))


def _rows(path) -> list[dict]:
    with path.open(newline="", encoding="utf-8") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _buffer(out) -> dict:
    state = torch.load(out / "checkpoint.pt", weights_only=False)["buffer"]
    return {k: state[k] for k in ("obs", "actions", "rewards", "terminated", "valid")}


# one env ------------------------------------------------------------------------------
@pytest.mark.parametrize(("u", "k"), [(0, 1), (1, 1), (2, 1), (4, 1), (1, 2), (1, 3), (1, 5)])
def test_updates_due_is_the_train_freq_rule_at_one_env_step_a_time(u, k):
    """u updates every k-th step, u or k being 1 (every schedule the old rule was given)."""
    for step in range(1, 40):
        old = u if step % k == 0 else 0
        assert updates_due(step - 1, step, Fraction(u, k)) == old


def test_updates_due_spreads_a_ratio_over_vector_steps():
    rate = Fraction(1, 4)
    per_step = [updates_due(s, s + 6, rate) for s in range(0, 600, 6)]
    assert sum(per_step) == 150 and set(per_step) == {1, 2}  # 6 x 1/4 = 1.5 a vector step


@pytest.mark.parametrize(("ratio", "freq"), [(1.0, 1), (0.5, 2)])
def test_one_env_with_utd_is_the_run_of_its_train_freq(tmp_path, ratio, freq):
    method, cfg = get_method("dt-td3-ego-link"), _quick()
    a = train_method(method, _spec(train_freq=freq), tmp_path / "freq", cfg=cfg)
    b = train_method(method, _spec(utd=ratio), tmp_path / "utd", cfg=cfg)
    assert _rows(tmp_path / "freq" / "train.csv") == _rows(tmp_path / "utd" / "train.csv")
    for name, array in _buffer(tmp_path / "freq").items():
        assert torch.equal(array, _buffer(tmp_path / "utd")[name]), name
    assert a["updates"] == b["updates"] == (160 - 40) // freq
    assert "envs" not in a["run"] and "utd" not in a["run"]  # one env's record as before


# N envs -------------------------------------------------------------------------------
class _Recorder(VectorWrapper):
    """Keeps every vector step's (obs, actions, rewards, next obs, terminated, truncated)."""

    def __init__(self, env):
        super().__init__(env)
        self.steps, self._obs = [], None

    def reset(self, **kwargs):
        self._obs, info = self.env.reset(**kwargs)
        return self._obs, info

    def step(self, actions):
        out = next_obs, rewards, terminated, truncated, _ = self.env.step(actions)
        self.steps.append((self._obs, np.array(actions), rewards, next_obs, terminated, truncated))
        self._obs = next_obs
        return out


def _vector_learner(utd: float, seed: int = 3) -> Learner:
    method, cfg = get_method("dt-td3-ego-safe"), _quick()
    env = _Recorder(make_vec_env(method, cfg, N))
    single = make_env(method, cfg)
    td3 = TD3Config(buffer_size=2000, learning_starts=40, batch_size=16)
    agent = TD3Agent(single.observation_space, single.action_space, td3, preset="mlp", seed=seed)
    learner = Learner(env, agent, np.random.default_rng(seed), utd=utd)
    learner.start(seed=seed)
    return learner


def test_n_envs_store_exactly_the_flown_transitions_and_count_n_steps():
    learner = _vector_learner(utd=0.25)
    vector_steps = 30
    ended = sum(len(learner.vector_step()) for _ in range(vector_steps))
    want, done_before = [], np.zeros(N, bool)
    for obs, actions, rewards, next_obs, terminated, truncated in learner.env.steps:
        flew = ~done_before  # a mission that ended last step was reset: nothing flown
        want += [
            (obs[i], actions[i], rewards[i], next_obs[i], terminated[i])
            for i in np.flatnonzero(flew)
        ]
        done_before = flew & (terminated | truncated)
    resets = sum(int(s[4].sum() + s[5].sum()) for s in learner.env.steps[:-1])
    assert ended >= N and len(want) == N * vector_steps - resets  # reset steps left out
    buf = learner.buffer
    assert len(buf) == len(want)
    for j, (obs, action, reward, next_obs, terminated) in enumerate(want):
        slot = 2 * j  # pairs in the order the missions flew
        assert buf.valid[slot] and not buf.valid[slot + 1]
        np.testing.assert_array_equal(buf.obs[slot], buf.encode(obs))
        np.testing.assert_array_equal(buf.obs[slot + 1], buf.encode(next_obs))
        np.testing.assert_array_equal(buf.actions[slot], action)
        assert buf.rewards[slot] == np.float32(reward) and buf.terminated[slot] == terminated
    assert learner.step == N * vector_steps
    assert learner.agent.n_updates == math.floor(120 * 0.25) - math.floor(40 * 0.25)


def test_n_envs_episodes_are_those_that_ended_with_their_returns():
    learner = _vector_learner(utd=0.0)
    returns, done_before, seen = np.zeros(N), np.zeros(N, bool), 0
    for _ in range(25):
        episodes = learner.vector_step()
        _, _, rewards, _, terminated, truncated = learner.env.steps[-1]
        flew = ~done_before
        returns[flew] += rewards[flew]
        ended = np.flatnonzero(flew & (terminated | truncated))
        assert [e.ret for e in episodes] == pytest.approx(returns[ended].tolist())
        assert all("completed" in e.info and "slots" in e.info for e in episodes)
        returns[ended], done_before, seen = 0.0, flew & (terminated | truncated), seen + len(ended)
    assert seen >= N


def test_a_run_on_n_envs_records_resumes_and_refuses_another_n(tmp_path):
    method, cfg, out = get_method("dt-td3-ego-link"), _quick(), tmp_path / "run"
    first = train_method(method, _spec(envs=N), out, cfg=cfg)
    assert first["steps"] == 160 and first["run"]["envs"] == N
    assert first["td3"]["batch_size"] == 16
    done = len(_rows(out / "train.csv"))
    record = train_method(method, _spec(envs=N, steps=320), out, resume=True, cfg=cfg)
    assert record["steps"] == 320
    assert record["updates"] == math.floor(320 * 0.25) - math.floor(40 * 0.25)
    rows = _rows(out / "train.csv")
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    assert len(rows) > done and int(rows[-1]["step"]) <= 320
    from skytwin.learning.learner import TrainingError

    with pytest.raises(TrainingError, match=f"trained with --envs {N}"):
        train_method(method, _spec(steps=400), out, resume=True, cfg=cfg)
