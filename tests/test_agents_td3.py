"""TD3/DDPG update mechanics: TD loss, soft targets, delays, bootstrapping, save/load."""

import dataclasses

import numpy as np
import pytest
import torch
from gymnasium import spaces

from skytwin.agents import (
    Batch,
    CheckpointError,
    NonFiniteLossError,
    TD3Agent,
    ddpg_config,
    resolve_device,
)
from skytwin.config import TD3Config

OBS = spaces.Box(-5.0, 5.0, (4,), np.float32)
ACT = spaces.Box(-1.0, 1.0, (2,), np.float32)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """One torch thread: on a shared 2-core machine two threads can run 20x slower."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _batch(n=32, seed=0, terminated=None):
    g = torch.Generator().manual_seed(seed)
    term = (
        torch.zeros(n) if terminated is None else torch.as_tensor(terminated, dtype=torch.float32)
    )
    return Batch(
        obs=torch.randn(n, 4, generator=g),
        actions=torch.rand(n, 2, generator=g) * 2 - 1,
        rewards=torch.randn(n, generator=g),
        next_obs=torch.randn(n, 4, generator=g),
        terminated=term,
    )


def _agent(**changes):
    cfg = dataclasses.replace(TD3Config(lr=1e-3), **changes)
    return TD3Agent(OBS, ACT, cfg, preset="mlp", device="cpu", seed=0)


def _flat(module):
    return torch.cat([p.detach().flatten() for p in module.parameters()]).clone()


def test_repeated_critic_updates_on_a_fixed_batch_reduce_the_td_loss():
    agent, batch = _agent(policy_delay=1000), _batch(64)
    losses = [agent.update(batch)["critic_loss"] for _ in range(80)]
    assert np.mean(losses[-10:]) < 0.2 * np.mean(losses[:10])


def test_targets_move_by_tau_after_a_policy_update():
    tau = 0.1
    agent, batch = _agent(policy_delay=1, tau=tau), _batch()
    old_actor_t, old_critic_t = _flat(agent.actor_target), _flat(agent.critic_targets)
    agent.update(batch)
    new_actor, new_critic = _flat(agent.actor), _flat(agent.critics)
    assert not torch.equal(new_actor, old_actor_t)  # the online nets did move
    torch.testing.assert_close(
        _flat(agent.actor_target), tau * new_actor + (1 - tau) * old_actor_t, rtol=0, atol=1e-7
    )
    torch.testing.assert_close(
        _flat(agent.critic_targets), tau * new_critic + (1 - tau) * old_critic_t, rtol=0, atol=1e-7
    )


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_actor_and_targets_update_every_policy_delay_critic_updates(delay):
    agent, batch = _agent(policy_delay=delay), _batch()
    for i in range(1, 3 * delay + 1):
        actor, target = _flat(agent.actor), _flat(agent.critic_targets)
        critic = _flat(agent.critics)
        info = agent.update(batch)
        due = i % delay == 0
        assert ("actor_loss" in info) == due
        assert (not torch.equal(actor, _flat(agent.actor))) == due
        assert (not torch.equal(target, _flat(agent.critic_targets))) == due
        assert not torch.equal(critic, _flat(agent.critics))  # the critics move every time


def test_ddpg_is_td3_with_one_critic_no_smoothing_and_no_delay():
    cfg = ddpg_config(TD3Config())
    assert (cfg.n_critics, cfg.target_noise, cfg.policy_delay) == (1, 0.0, 1)
    assert cfg.lr == TD3Config().lr
    agent = TD3Agent(OBS, ACT, cfg, preset="mlp", device="cpu")
    assert len(agent.critics) == 1 and len(agent.critic_targets) == 1
    assert "actor_loss" in agent.update(_batch())


def _target_by_hand(agent, batch):
    with torch.no_grad():
        next_action = agent.actor_target(batch.next_obs)
        qs = torch.stack([q(batch.next_obs, next_action) for q in agent.critic_targets])
        return batch.rewards + agent.cfg.gamma * qs.min(0).values


def test_no_bootstrap_through_terminated_but_through_truncated():
    # Rows 0, 2 terminated; rows 1, 3 truncated or ongoing: both have terminated = 0.
    agent = _agent(target_noise=0.0, gamma=0.9)
    batch = _batch(4, terminated=[1, 0, 1, 0])
    target = agent.td_target(batch)
    by_hand = _target_by_hand(agent, batch)
    torch.testing.assert_close(target[[0, 2]], batch.rewards[[0, 2]], rtol=0, atol=0)
    torch.testing.assert_close(target[[1, 3]], by_hand[[1, 3]])
    assert not torch.allclose(by_hand[[1, 3]], batch.rewards[[1, 3]])


def test_clipped_double_q_takes_the_smaller_target_critic():
    agent = _agent(target_noise=0.0)
    with torch.no_grad():
        agent.critic_targets[1].net[-1].bias.add_(100.0)  # critic 2 now always larger
    batch = _batch(8)
    next_action = agent.actor_target(batch.next_obs)
    q1 = agent.critic_targets[0](batch.next_obs, next_action)
    want = batch.rewards + agent.cfg.gamma * q1
    torch.testing.assert_close(agent.td_target(batch), want.detach())


def test_a_nan_loss_raises_and_changes_nothing():
    agent, batch = _agent(), _batch()
    batch.rewards[3] = float("nan")
    before = _flat(agent.critics)
    with pytest.raises(NonFiniteLossError, match="critic loss is nan"):
        agent.update(batch)
    assert torch.equal(before, _flat(agent.critics)) and agent.n_updates == 0


def test_save_then_load_gives_identical_actions(tmp_path):
    img = spaces.Box(-1.0, 1.0, (2, 100, 100), np.float32)
    agent = TD3Agent(img, spaces.Box(-1, 1, (3,)), TD3Config(), preset="compact", seed=3)
    path = tmp_path / "agent.pt"
    agent.save(path)
    loaded = TD3Agent.load(path, img, spaces.Box(-1, 1, (3,)))
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs = rng.uniform(-1, 1, img.shape).astype(np.float32)
        np.testing.assert_array_equal(agent.act(obs), loaded.act(obs))
    assert loaded.preset == "compact" and loaded.cfg == agent.cfg


def test_load_of_a_missing_or_corrupt_file_is_a_clear_error(tmp_path):
    with pytest.raises(CheckpointError, match="no such file"):
        TD3Agent.load(tmp_path / "nope.pt", OBS, ACT)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match=r"bad\.pt.*corrupt"):
        TD3Agent.load(bad, OBS, ACT)


def test_exploration_is_clipped_gaussian_noise_around_the_policy():
    agent = _agent(exploration_noise=0.3)
    with torch.no_grad():
        agent.actor.net[-1].weight.zero_()
        agent.actor.net[-1].bias.zero_()  # pi(s) = tanh(0) = 0
    obs = np.zeros(4, np.float32)
    rng = np.random.default_rng(0)
    draws = np.stack([agent.explore(obs, rng) for _ in range(2000)])
    assert np.all(np.abs(draws) <= 1.0) and np.all(agent.act(obs) == 0.0)
    assert np.abs(draws.mean(0)).max() < 0.03  # 4.5 standard errors
    assert np.allclose(draws.std(0), 0.3, atol=0.03)
    quiet = _agent(exploration_noise=0.0)
    np.testing.assert_array_equal(quiet.explore(obs, rng), quiet.act(obs))
    assert resolve_device(None).type == ("cuda" if torch.cuda.is_available() else "cpu")


def test_td3_bc_pulls_the_actor_to_the_batch_actions_and_alpha_0_is_plain_td3():
    """With a small alpha the TD3+BC actor loss is behaviour cloning: the actor's actions
    approach the batch's; the plain loss does not. An actor critic-only update leaves the
    actor as it was, and imitate() alone fits it too."""
    batch = _batch(n=64)

    def gap(agent):
        with torch.no_grad():
            return float((agent.actor(batch.obs) - batch.actions).pow(2).mean())

    bc, plain = _agent(bc_alpha=1e-4, policy_delay=1), _agent(policy_delay=1)
    start = gap(bc)
    for _ in range(300):
        bc.update(batch)
        plain.update(batch)
    assert gap(bc) < 0.3 * start and gap(plain) > 0.5 * start
    frozen = _agent()
    before = _flat(frozen.actor)
    for _ in range(4):
        frozen.update(batch, actor=False)
    assert torch.equal(_flat(frozen.actor), before)
    cloned = _agent()
    for _ in range(300):
        cloned.imitate(batch)
    assert gap(cloned) < 0.3 * start


def test_compiled_networks_learn_what_eager_ones_do(monkeypatch):
    """compile_networks keeps the parameters and their names; updates agree to rounding.

    The test compiles with ``aot_eager`` (graph capture and autograd as inductor sees them,
    without its C++ build, which takes a minute); benchmarks/td3_variants.py times inductor.
    """
    from skytwin.agents import td3

    monkeypatch.setattr(td3, "COMPILE_BACKEND", "aot_eager")
    cfg = TD3Config(lr=1e-3, policy_delay=1)
    eager = TD3Agent(OBS, ACT, cfg, preset="mlp", device="cpu", seed=0)
    compiled = TD3Agent(OBS, ACT, cfg, preset="mlp", device="cpu", seed=0, compile_networks=True)
    assert compiled.critics.state_dict().keys() == eager.critics.state_dict().keys()
    for i in range(5):
        batch = _batch(32, seed=i)
        a, b = eager.update(batch), compiled.update(batch)
        assert a["critic_loss"] == pytest.approx(b["critic_loss"], rel=1e-5, abs=1e-6)
    for x, y in ((eager.actor, compiled.actor), (eager.critics, compiled.critics)):
        assert torch.allclose(_flat(x), _flat(y), atol=1e-5)
    assert not torch.equal(_flat(eager.actor), _flat(TD3Agent(OBS, ACT, cfg, "mlp", "cpu").actor))
