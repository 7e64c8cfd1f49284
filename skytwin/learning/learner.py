"""The off-policy loop every training in skytwin runs (:class:`Learner`) and its errors.

What: act (uniform random for the first ``learning_starts`` steps, then the actor plus
Gaussian exploration noise), store the agent's input, learn (``utd`` updates per env
step, kept exact as a fraction), cut at the run's step budget; on one env or on a
Gymnasium vector env (N missions stepped together). Why here: the one training driver
(``skytwin.learning.driver``) flies it for both kinds of run,
:func:`skytwin.learning.loop.train` (any env: the Pendulum benchmark, the tests) and
:func:`skytwin.learning.method_run.train_method` (a method of the registry).

Actions: the agent acts in [-1, 1]^A, mapped linearly onto the env's Box bounds
(:func:`to_env_action`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import VectorEnv

from skytwin.agents import ReplayBuffer, TD3Agent


class TrainingError(RuntimeError):
    """A run cannot start, resume or go on (bad checkpoint, non-finite loss, ...)."""


class TrainingDivergedError(TrainingError):
    """A loss became NaN or inf; training stopped and the last good checkpoint is kept."""


def to_env_action(action: np.ndarray, space: gym.spaces.Box) -> np.ndarray:
    """Map an action in [-1, 1]^A linearly onto the Box bounds of ``space``.

    Bounds of [-1, 1] (every skytwin env) leave the action as it is.
    """
    if np.all(space.low == -1.0) and np.all(space.high == 1.0):
        return np.asarray(action, dtype=space.dtype)
    unit = (np.clip(action, -1.0, 1.0) + 1.0) / 2.0
    return (space.low + unit * (space.high - space.low)).astype(space.dtype)


def _check_env(env: gym.Env, agent: TD3Agent) -> None:
    """Raise ValueError unless the (one env's) spaces fit the agent."""
    space, obs_space = _single(env, "action_space"), _single(env, "observation_space")
    if not isinstance(space, gym.spaces.Box) or not np.all(np.isfinite(space.low + space.high)):
        raise ValueError(f"the env's action space must be a bounded Box, got {space!r}")
    if space.shape != agent.action_space.shape:
        raise ValueError(f"env actions {space.shape} != agent actions {agent.action_space.shape}")
    if obs_space.shape != agent.obs_space.shape:
        raise ValueError(
            f"env observations {obs_space.shape} != agent observations {agent.obs_space.shape}"
        )


@dataclass(frozen=True)
class Episode:
    """One training episode as the :class:`Learner` flew it."""

    ret: float
    """Sum of the rewards."""
    length: int
    """Env steps."""
    info: dict[str, Any]
    """The last step's ``info`` (with the env's episode metrics when the run cut it)."""
    losses: dict[str, float]
    """The last update's losses ({} before learning starts)."""
    cut: bool
    """The run's step budget ended the episode (stored as truncated)."""


class Learner:
    """The off-policy loop every training in skytwin runs: act, store, learn.

    Uniform random actions for the first ``learning_starts`` steps, then the actor's
    action plus Gaussian exploration noise; the agent's input (``agent.preprocess``:
    the pooled maps of the conv presets, the observation itself otherwise) goes into the
    replay buffer; after step ``learning_starts`` (and from ``refill_until`` on, a
    resume without a stored buffer), ``utd`` updates per env step: ``floor(s * utd)``
    updates in all by env step s (:func:`updates_due`; ``updates_per_step`` every
    ``train_freq`` steps when either is 1). Its state (agent, buffer, rng states, step)
    is what a checkpoint needs.

    On a ``gymnasium.vector.VectorEnv`` of N envs (next-step autoreset), :meth:`start`
    then :meth:`vector_step` replace :meth:`episode`: a vector step is N env steps, stores
    the transitions of the envs that stepped (not those of the envs resetting after an
    end, whose action the env ignores) as pairs (``ReplayBuffer.add_pairs``), then takes
    the updates due; it returns the episodes that ended.

    Args:
        env: any Gymnasium env (or vector env) with Box observations and a bounded Box
            action space.
        agent: the TD3/DDPG agent (trained in place).
        rng: noise, random actions and minibatch sampling.
        train_freq: env steps per update round.
        updates_per_step: updates per round.
        utd: updates per env step (a vector step of N envs owes N x utd); None is
            ``updates_per_step / train_freq``.
        teacher: a policy (``reset(env)``, ``act(obs, env)``) whose action plus the
            exploration noise replaces the uniform random one before ``learning_starts``;
            learning then starts with :meth:`clone` (None: uniform random, the paper's
            loop).
    """

    def __init__(
        self,
        env: gym.Env,
        agent: TD3Agent,
        rng: np.random.Generator,
        train_freq: int = 1,
        updates_per_step: int = 1,
        teacher: Any = None,
        utd: float | None = None,
    ) -> None:
        self.n_envs = env.num_envs if isinstance(env, VectorEnv) else None
        if self.n_envs is not None and teacher is not None:
            raise ValueError("a teacher acts on one env; it cannot teach a vector env")
        _check_env(env, agent)
        self.env, self.agent, self.rng, self.teacher = env, agent, rng, teacher
        self.utd = Fraction(updates_per_step, train_freq) if utd is None else _fraction(utd)
        capacity = agent.cfg.buffer_size
        self.buffer = ReplayBuffer(
            agent.input_space,
            agent.action_space,
            capacity,
            reserve_slots=capacity if self.n_envs is not None else None,  # pairs: 2 slots each
            device=agent.device,
        )
        self.step = 0
        self.refill_until = 0
        space = _single(env, "action_space")
        self._unit_actions = bool(np.all(space.low == -1.0) and np.all(space.high == 1.0))

    def action(self, obs: np.ndarray) -> np.ndarray:
        """The behaviour action: pi(s) plus Gaussian noise once learning has started.

        Before ``learning_starts``: uniform random, or the teacher's action plus noise.
        """
        td3 = self.agent.cfg
        if self.step >= td3.learning_starts:
            return self.agent.explore(obs, self.rng)
        if self.teacher is None:
            return self.rng.uniform(-1.0, 1.0, self.agent.action_dim).astype(np.float32)
        noise = self.rng.normal(0.0, td3.exploration_noise, size=self.agent.action_dim)
        taught = np.asarray(self.teacher.act(obs, self.env), dtype=float)
        return np.clip(taught + noise, -1.0, 1.0).astype(np.float32)

    def learn(self, before: int | None = None) -> dict[str, float]:
        """The updates due from env step ``before`` (default: the last one) to this one.

        Returns the last update's losses ({} when none is due).

        Raises:
            NonFiniteLossError: a loss became NaN or inf.
        """
        td3 = self.agent.cfg
        ready = self.step > td3.learning_starts and self.step >= self.refill_until
        due = updates_due(self.step - 1 if before is None else before, self.step, self.utd)
        if not ready or not due or len(self.buffer) < td3.batch_size:
            return {}
        if self.teacher is not None and self.step == td3.learning_starts + 1:
            return self.clone()
        info: dict[str, float] = {}
        for _ in range(due):
            info = self.agent.update(self.buffer.sample(td3.batch_size, self.rng))
        return info

    def clone(self) -> dict[str, float]:
        """Start from the teacher; the last losses.

        ``clone_updates`` behaviour-cloning steps on the buffer (the teacher's actions plus
        noise), the targets synced, then as many critic-only updates.
        """
        td3 = self.agent.cfg
        info: dict[str, float] = {}
        for _ in range(td3.clone_updates):
            batch = self.buffer.sample(td3.batch_size, self.rng)
            info["imitation_loss"] = self.agent.imitate(batch)
        self.agent.sync_targets()
        for _ in range(td3.clone_updates):
            info |= self.agent.update(self.buffer.sample(td3.batch_size, self.rng), actor=False)
        return info

    def episode(
        self,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
        stop_at: int | None = None,
        on_step: Callable[[dict[str, float]], None] | None = None,
    ) -> Episode:
        """Fly one training episode, learning as it goes.

        Args:
            seed: the reset's seed (None: the env's stream goes on).
            options: the reset's options.
            stop_at: the run's step budget: the episode is cut (truncated) there.
            on_step: called after every step with that step's losses ({} if none).
        """
        obs, _ = self.env.reset(seed=seed, options=options)
        if self.teacher is not None:
            self.teacher.reset(self.env)
        stored = self.agent.preprocess(obs)
        ret, length, losses, done, cut = 0.0, 0, {}, False, False
        info: dict[str, Any] = {}
        while not done:
            action = self.action(obs)
            env_action = (
                action if self._unit_actions else to_env_action(action, self.env.action_space)
            )
            next_obs, reward, terminated, truncated, info = self.env.step(env_action)
            cut = not (terminated or truncated) and stop_at is not None and self.step + 1 >= stop_at
            if cut:
                truncated, info = True, info | _episode_metrics(self.env)
            next_stored = self.agent.preprocess(next_obs)
            self.buffer.add(stored, action, float(reward), next_stored, terminated, truncated)
            obs, stored, done = next_obs, next_stored, terminated or truncated
            self.step, length, ret = self.step + 1, length + 1, ret + float(reward)
            new = self.learn()
            losses = new or losses
            if on_step is not None:
                on_step(new)
        return Episode(ret, length, info, losses, cut)

    # N envs at once ----------------------------------------------------------------
    def start(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        """Reset every env of the vector env; :meth:`vector_step` goes on from there."""
        obs, _ = self.env.reset(seed=seed, options=options)
        n = self.n_envs
        self._obs, self._stored = obs, self.agent.preprocess_batch(obs)
        self._resetting = np.zeros(n, bool)
        self._returns, self._lengths = np.zeros(n), np.zeros(n, dtype=np.int64)
        self._losses: dict[str, float] = {}

    def vector_actions(self, obs: np.ndarray) -> np.ndarray:
        """The behaviour actions (N, A): :meth:`action`'s rule for N observations."""
        td3, shape = self.agent.cfg, (len(obs), self.agent.action_dim)
        if self.step < td3.learning_starts:
            return self.rng.uniform(-1.0, 1.0, shape).astype(np.float32)
        noise = self.rng.normal(0.0, td3.exploration_noise, size=shape)
        return np.clip(self.agent.act_batch(obs) + noise, -1.0, 1.0).astype(np.float32)

    def vector_step(self) -> list[Episode]:
        """One step of every env (N env steps), its transitions stored, the updates due.

        Returns the episodes that ended at this step. A run that stops here leaves its
        episodes in flight cut: their transitions are stored, each pair bootstrapping
        from its next observation, and no Episode is made for them.
        """
        actions = self.vector_actions(self._obs)
        space = self.env.single_action_space
        env_actions = actions if self._unit_actions else to_env_action(actions, space)
        next_obs, rewards, terminated, truncated, info = self.env.step(env_actions)
        next_stored = self.agent.preprocess_batch(next_obs)
        live = ~self._resetting  # the others were reset: their action was not flown
        self.buffer.add_pairs(
            self._stored[live], actions[live], rewards[live], next_stored[live], terminated[live]
        )
        before, self.step = self.step, self.step + self.n_envs
        self._returns[live] += rewards[live]
        self._lengths[live] += 1
        self._losses = self.learn(before) or self._losses
        ended = np.flatnonzero(live & (terminated | truncated))
        episodes = [self._ended(i, info) for i in ended.tolist()]
        self._obs, self._stored = next_obs, next_stored
        self._resetting = live & (terminated | truncated)
        return episodes

    def _ended(self, i: int, info: dict[str, Any]) -> Episode:
        ep = Episode(
            float(self._returns[i]),
            int(self._lengths[i]),
            mission_info(info, i),
            self._losses,
            False,
        )
        self._returns[i], self._lengths[i] = 0.0, 0
        return ep

    def _env_rngs(self) -> list[np.random.Generator]:
        if self.n_envs is None:
            return [self.env.unwrapped.np_random]
        return list(self.env.mission_rngs)

    # checkpoints ---------------------------------------------------------------------
    def state(self, with_buffer: bool = True) -> dict[str, Any]:
        """Agent, rng states and (``with_buffer``) the replay buffer, for a checkpoint.

        ``env_rng`` is the env's stream, or a list of the vector env's missions' streams.
        """
        env_rngs = [g.bit_generator.state for g in self._env_rngs()]
        return {
            "agent": self.agent.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "env_rng": env_rngs[0] if self.n_envs is None else env_rngs,
            "buffer": self.buffer.state_dict() if with_buffer else None,
        }

    def restore(self, state: dict[str, Any], step: int) -> bool:
        """Continue from :meth:`state` at env step ``step``; True if the buffer was in it.

        A vector env is then :meth:`start` ed again: its missions in flight at the
        checkpoint are not resumed; fresh cities are drawn from the restored streams.
        """
        self.agent.load_state_dict(state["agent"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        saved = state["env_rng"] if self.n_envs is not None else [state["env_rng"]]
        rngs = self._env_rngs()
        if len(saved) != len(rngs):
            raise ValueError(f"the checkpoint holds {len(saved)} env streams, not {len(rngs)}")
        for rng, rng_state in zip(rngs, saved, strict=True):
            rng.bit_generator.state = rng_state
        self.step = int(step)
        if state.get("buffer") is None:
            return False
        self.buffer.load_state_dict(state["buffer"])
        return True


def updates_due(before: int, after: int, utd: Fraction) -> int:
    """Updates owed from env step ``before`` to ``after``: ``floor(after u) - floor(before u)``.

    At one env step a time with utd = 1 / k that is one update every k-th step, with
    utd = u (a whole number) u every step: ``train_freq`` and ``updates_per_step``.
    """
    return math.floor(after * utd) - math.floor(before * utd)


def _fraction(utd: float) -> Fraction:
    """``utd`` exactly when it is a short decimal or 1 / k (0.25, 1 / 3, 2)."""
    if not (math.isfinite(utd) and utd >= 0):
        raise ValueError(f"utd = {utd!r} must be a finite number >= 0")
    return Fraction(utd).limit_denominator(10**6)


def _single(env: Any, name: str) -> gym.Space:
    """A (vector) env's space of one env."""
    return getattr(env, f"single_{name}") if isinstance(env, VectorEnv) else getattr(env, name)


def mission_info(info: Mapping[str, Any], i: int) -> dict[str, Any]:
    """Env i's entries of a Gymnasium vector info (its masked keys, nested dicts too)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_") or not info.get(f"_{key}", np.zeros(i + 1, bool))[i]:
            continue
        out[key] = mission_info(value, i) if isinstance(value, Mapping) else value[i].item()
    return out


def _episode_metrics(env: gym.Env) -> dict[str, Any]:
    """The env's end-of-episode metrics for a cut episode, if it reports them."""
    metrics = getattr(env.unwrapped, "episode_metrics", None)
    return metrics() if callable(metrics) else {}
