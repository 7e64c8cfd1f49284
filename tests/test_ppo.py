"""PPO: advantages against a brute-force sum, the reward scale, the update's direction,
and a method's PPO run through the one driver (train, resume, fly the shipped policy)."""

import csv
import json

import numpy as np
import pytest
import torch
from gymnasium import spaces
from gymnasium.wrappers.utils import RunningMeanStd
from typer.testing import CliRunner

from skytwin.agents.ppo import PPOAgent, PPOConfig
from skytwin.jobs.cli import app
from skytwin.learning.ppo import _advantages

RUNNER = CliRunner()


def _brute_gae(roll, gamma, lam):
    """Each advantage as the discounted sum of the deltas to its episode's end (or the
    rollout's), written out term by term."""
    values, rewards, slots = roll["values"], roll["rewards"], len(roll["values"])
    out = np.zeros_like(values)
    for i in range(values.shape[1]):
        for t in range(slots):
            if not roll["valid"][t, i]:
                continue
            total, k = 0.0, t
            while k < slots:
                following = roll["last_values"][i] if k == slots - 1 else values[k + 1, i]
                nonterminal = 0.0 if roll["terminated"][k, i] else 1.0
                delta = rewards[k, i] + gamma * nonterminal * following - values[k, i]
                total += (gamma * lam) ** (k - t) * delta
                if roll["done"][k, i]:
                    break
                k += 1
            out[t, i] = total
    return out


def test_advantages_equal_the_discounted_sum_of_deltas_up_to_each_episode_end():
    rng = np.random.default_rng(3)
    slots, n = 12, 5
    done = rng.random((slots, n)) < 0.2
    terminated = done & (rng.random((slots, n)) < 0.5)  # the others: cut by the time limit
    valid = np.ones((slots, n), bool)
    valid[1:] = ~done[:-1]  # the step after an end only resets: no transition
    done &= valid
    terminated &= valid
    roll = {
        "values": rng.normal(size=(slots, n)).astype(np.float32),
        "rewards": np.where(valid, rng.normal(size=(slots, n)), 0).astype(np.float32),
        "terminated": terminated,
        "done": done,
        "valid": valid,
        "last_values": rng.normal(size=n).astype(np.float32),
    }
    got = _advantages(roll, 0.97, 0.9)
    np.testing.assert_allclose(got, _brute_gae(roll, 0.97, 0.9), rtol=1e-5, atol=1e-5)
    assert np.all(got[~valid] == 0)


def test_the_running_scale_is_the_variance_of_everything_folded_in():
    rng = np.random.default_rng(0)
    parts = [rng.normal(2.0, 3.0, size=k) for k in (1, 7, 50, 3)]
    scale = RunningMeanStd(shape=())  # what the learner scales rewards with
    for x in parts:
        scale.update(x)
    everything = np.concatenate(parts)
    assert scale.var == pytest.approx(everything.var(), rel=1e-3)
    assert scale.mean == pytest.approx(everything.mean(), rel=1e-3)


def test_an_update_makes_actions_with_positive_advantage_likelier():
    space = spaces.Box(-1.0, 1.0, (4,), np.float32)
    act = spaces.Box(-1.0, 1.0, (2,), np.float32)
    agent = PPOAgent(space, act, PPOConfig(epochs=2, minibatches=2), seed=0)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (256, 4)).astype(np.float32)
    actions, logp, values = agent.sample(obs)
    advantages = np.where(actions[:, 0] > agent.act_batch(obs)[:, 0], 1.0, -1.0)
    batch = {"obs": obs, "actions": actions, "logp": logp,
             "advantages": advantages.astype(np.float32), "returns": values}  # fmt: skip
    before = agent.act_batch(obs)[:, 0].mean()
    losses = agent.update(batch, rng, 3e-3)
    assert agent.n_updates == 4 and set(losses) >= {"actor_loss", "critic_loss", "approx_kl"}
    assert agent.act_batch(obs)[:, 0].mean() > before  # towards the better actions
    state = agent.state_dict()
    twin = PPOAgent(space, act, PPOConfig(epochs=2, minibatches=2), seed=1)
    twin.load_state_dict(state)
    np.testing.assert_array_equal(twin.act_batch(obs), agent.act_batch(obs))
    with pytest.raises(ValueError, match="'mlp' preset"):
        PPOAgent(space, act, preset="compact")
    assert torch.isfinite(agent.log_std).all()


SHORT = "[slot]\nmax_slots = 20\n"


def test_a_ppo_run_trains_resumes_and_ships_a_policy_that_flies(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    run = tmp_path / "run"
    args = ["train", "--method", "dt-ppo-ego-link", "--config", str(config), "--envs", "4",
            "--eval-every", "4", "--checkpoint-every", "2", "--threads", "1",
            "--out", str(run)]  # fmt: skip
    first = RUNNER.invoke(app, [*args, "--steps", "256"])
    assert first.exit_code == 0, first.output
    record = json.loads((run / "policy.json").read_text())
    assert record["steps"] == 256 and record["algo"] == "ppo" and "ppo" in record
    assert record["updates"] == 4 * 4  # one rollout of 64 slots x 4 envs: 4 epochs x 4
    more = RUNNER.invoke(app, [*args, "--steps", "512", "--resume"])
    assert more.exit_code == 0, more.output
    record = json.loads((run / "policy.json").read_text())
    assert record["steps"] == 512 and record["updates"] == 2 * 16
    flown = RUNNER.invoke(app, ["evaluate", "--method", "dt-ppo-ego-link", "--config",
                                str(config), "--policy", str(run / "policy.pt"), "--seeds",
                                "0:2", "--workers", "1",
                                "--json", str(tmp_path / "e.json")])  # fmt: skip
    assert flown.exit_code == 0, flown.output
    assert json.loads((tmp_path / "e.json").read_text())["aggregate"]["missions"] == 2


def test_a_rollout_on_the_batched_env_masks_exactly_the_reset_steps():
    """With next-step autoreset the step after each end is no transition: the update sees
    N x T minus one sample for every mission that ended before the rollout's last slot."""
    from skytwin.config import Config
    from skytwin.env.factory import make_vec_env
    from skytwin.learning.ppo import PPOLearner
    from skytwin.methods import get_method

    method = get_method("dt-ppo-ego-link")
    cfg = Config().override({"slot.max_slots": 20})
    env = make_vec_env(method, cfg, 3)
    agent = PPOAgent(env.single_observation_space, env.single_action_space,
                     PPOConfig(rollout_slots=50, epochs=1, minibatches=1), seed=0)  # fmt: skip
    seen = {}
    update = agent.update
    agent.update = lambda batch, rng, lr: (
        seen.setdefault("n", len(batch["obs"])) and update(batch, rng, lr)
    )
    learner = PPOLearner(env, agent, np.random.default_rng(0), total_steps=10_000)
    learner.start(seed=0)
    rollout = learner._rollout
    kept = {}

    def spy():
        kept["roll"] = rollout()
        return kept["roll"]

    learner._rollout = spy
    episodes = learner.vector_step()
    done = kept["roll"]["done"]
    assert seen["n"] == 3 * 50 - int(done[:-1].sum()) and len(episodes) == int(done.sum()) > 0
    assert all(ep.length <= 20 for ep in episodes) and learner.step == 150
    assert not kept["roll"]["valid"][1:][done[:-1]].any()  # each end's next step is masked
    env.close()


def test_a_ppo_rollout_ending_many_episodes_validates_and_checkpoints_once(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SHORT)
    run = tmp_path / "run"
    got = RUNNER.invoke(app, ["train", "--method", "dt-ppo-ego-link", "--config", str(config),
                              "--envs", "4", "--eval-every", "2", "--checkpoint-every", "2",
                              "--threads", "1", "--steps", "512", "--out", str(run)])  # fmt: skip
    assert got.exit_code == 0, got.output
    with (run / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2  # one a rollout, though each ends about 12 episodes
    assert all(int(r["episode"]) % 2 == 0 for r in rows)
