"""The on-policy learner: PPO rollouts on the batched env, advantages, updates.

What: :class:`PPOLearner` has the surface of :class:`skytwin.learning.learner.Learner`
that the one training driver (``skytwin.learning.driver``) uses (``start``,
``vector_step``, ``step``, ``n_envs``, ``state``, ``restore``), so a PPO run is a
method's run like any other: same schedule, time cap, checkpoints, validation and logs.
One :meth:`~PPOLearner.vector_step` is a whole rollout: ``rollout_slots`` steps of the
N missions (N x ``rollout_slots`` env steps), then generalised advantage estimation
and the agent's update; it returns the episodes that ended in it.

Gymnasium 1.x next-step autoreset (the batched env's mode): the step after a mission's
end resets it and ignores its action, so that step is no transition; it is masked out
of the update and of the advantages. A mission cut by the time limit bootstraps from its
last observation's value (the observation the reset step starts from), one that ended
(all served, crashed) does not.

Rewards are scaled as Gymnasium's ``NormalizeReward`` (CleanRL's PPO) does: divided by
the running standard deviation of each mission's discounted return, then clipped to
+-10; the episode returns logged are the env's own.

The step count moves once a rollout and its update are whole: a run interrupted inside
one keeps the step of the last whole one (an update cut short has moved the agent, the
reward scale and the missions' streams move on; a resume starts fresh cities anyway).
The learning rate anneals over the run's ``--steps`` as given now: a run resumed with
more steps anneals over the new total from where it is.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium.wrappers.utils import RunningMeanStd

from skytwin.learning.learner import Episode, mission_info

REWARD_CLIP = 10.0
"""Scaled rewards are clipped to +- this."""


class PPOLearner:
    """PPO on a Gymnasium vector env (module docstring).

    Args:
        env: the batched env (N missions, next-step autoreset).
        agent: a :class:`skytwin.agents.ppo.PPOAgent` (trained in place).
        rng: mini-batch order.
        total_steps: the run's env steps (the learning rate reaches 0 there).
    """

    def __init__(self, env: Any, agent: Any, rng: np.random.Generator, total_steps: int) -> None:
        self.env, self.agent, self.rng = env, agent, rng
        self.n_envs = int(env.num_envs)
        self.total_steps = int(total_steps)
        self.step = 0
        self.refill_until = 0
        self.scale = RunningMeanStd(shape=())  # Gymnasium's, as its NormalizeReward uses
        self._losses: dict[str, float] = {}

    def start(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        """Reset every mission; :meth:`vector_step` goes on from there."""
        obs, _ = self.env.reset(seed=seed, options=options)
        n = self.n_envs
        self._obs = obs
        self._resetting = np.zeros(n, bool)
        self._returns, self._lengths = np.zeros(n), np.zeros(n, dtype=np.int64)
        self._discounted = np.zeros(n)

    def vector_step(self) -> list[Episode]:
        """One rollout and the update on it; the episodes that ended in the rollout."""
        cfg, agent = self.agent.cfg, self.agent
        lr = cfg.lr * max(0.0, 1.0 - self.step / self.total_steps)
        roll = self._rollout()
        advantages = _advantages(roll, cfg.gamma, cfg.gae_lambda)
        valid = roll["valid"].reshape(-1)
        flat = {key: roll[key].reshape(valid.size, *roll[key].shape[2:])[valid] for key in
                ("obs", "actions", "logp")}  # fmt: skip
        flat["advantages"] = advantages.reshape(-1)[valid].astype(np.float32)
        flat["returns"] = (advantages + roll["values"]).reshape(-1)[valid].astype(np.float32)
        self._losses = agent.update(flat, self.rng, lr) if valid.any() else self._losses
        self.step += valid.size  # counted once the rollout and its update are whole
        losses = self._losses
        return [Episode(ret, length, info, losses, False) for ret, length, info in roll["ended"]]

    def _rollout(self) -> dict[str, Any]:
        """``rollout_slots`` steps of every mission, with what the update needs."""
        cfg, n = self.agent.cfg, self.n_envs
        shape = (cfg.rollout_slots, n)
        obs = np.zeros((*shape, *self._obs.shape[1:]), np.float32)
        actions = np.zeros((*shape, self.agent.action_dim), np.float32)
        logp, values, rewards = (np.zeros(shape, np.float32) for _ in range(3))
        terminated, done, valid = (np.zeros(shape, bool) for _ in range(3))
        ended: list[tuple[float, int, dict[str, Any]]] = []
        for t in range(cfg.rollout_slots):
            action, logp[t], values[t] = self.agent.sample(self._obs)
            obs[t], actions[t] = self._obs, action
            step = self.env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
            next_obs, reward, term, trunc, info = step
            live = ~self._resetting
            rewards[t] = np.where(live, self._scaled(np.asarray(reward, float), live, cfg.gamma), 0)
            terminated[t], done[t], valid[t] = term & live, (term | trunc) & live, live
            self._returns[live] += reward[live]
            self._lengths[live] += 1
            for i in np.flatnonzero(done[t]).tolist():
                ret, length = float(self._returns[i]), int(self._lengths[i])
                ended.append((ret, length, mission_info(info, i)))
                self._returns[i], self._lengths[i], self._discounted[i] = 0.0, 0, 0.0
            self._resetting = done[t].copy()
            self._obs = next_obs
        return {
            "obs": obs, "actions": actions, "logp": logp, "values": values, "rewards": rewards,
            "terminated": terminated, "done": done, "valid": valid, "ended": ended,
            "last_values": self.agent.values(self._obs),
        }  # fmt: skip

    def _scaled(self, reward: np.ndarray, live: np.ndarray, gamma: float) -> np.ndarray:
        """``reward`` scaled by the running std of the discounted returns, clipped.

        The std is of the live missions' discounted returns; the clip is
        +-``REWARD_CLIP`` (as CleanRL's PPO does).
        """
        self._discounted[live] = self._discounted[live] * gamma + reward[live]
        if live.any():
            self.scale.update(self._discounted[live])
        std = float(np.sqrt(self.scale.var + 1e-8))
        return np.clip(reward / std, -REWARD_CLIP, REWARD_CLIP)

    # checkpoints ---------------------------------------------------------------------
    def state(self, with_buffer: bool = True) -> dict[str, Any]:
        """Agent, rng states, the missions' streams and the reward scale (no buffer)."""
        return {
            "agent": self.agent.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "env_rng": [g.bit_generator.state for g in self.env.mission_rngs],
            "reward_scale": [float(v) for v in (self.scale.count, self.scale.mean, self.scale.var)],
            "buffer": None,
        }

    def restore(self, state: dict[str, Any], step: int) -> bool:
        """Continue from :meth:`state` at env step ``step``; True (nothing to refill).

        The missions in flight at the checkpoint are not resumed: :meth:`start` draws
        fresh cities from the restored streams.
        """
        self.agent.load_state_dict(state["agent"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        rngs = self.env.mission_rngs
        saved = state["env_rng"]
        if len(saved) != len(rngs):
            raise ValueError(f"the checkpoint holds {len(saved)} env streams, not {len(rngs)}")
        for rng, rng_state in zip(rngs, saved, strict=True):
            rng.bit_generator.state = rng_state
        self.scale.count, self.scale.mean, self.scale.var = state["reward_scale"]
        self.step = int(step)
        return True


def _advantages(roll: dict[str, Any], gamma: float, lam: float) -> np.ndarray:
    """GAE(gamma, lambda) advantages (T, N); 0 at the masked reset steps.

    The value after step t is that of the observation at t + 1 (for a mission cut at t,
    its last observation, since the next step only resets it); after the last step,
    ``last_values``.
    """
    values, rewards = roll["values"], roll["rewards"]
    slots = len(values)
    out = np.zeros_like(values)
    running = np.zeros(values.shape[1], np.float32)
    for t in reversed(range(slots)):
        following = roll["last_values"] if t == slots - 1 else values[t + 1]
        delta = rewards[t] + gamma * (1.0 - roll["terminated"][t]) * following - values[t]
        running = delta + gamma * lam * (1.0 - roll["done"][t]) * running
        running = np.where(roll["valid"][t], running, 0.0).astype(np.float32)
        out[t] = running
    return out
