"""Train a TD3/DDPG agent on any Gymnasium env, resumably.

:func:`train` runs the paper's Algorithm 2 loop: uniform random actions for the first
``td3.learning_starts`` steps, then the actor's action plus Gaussian exploration noise;
``updates_per_step`` TD3 updates after every env step once learning has started; a
deterministic evaluation on a separate env every ``eval_every_steps`` steps (episodes
seeded ``eval_seed``, ``eval_seed + 1``, ..., the same ones every time) and at the end.

Actions: the agent acts in [-1, 1]^A, mapped linearly onto the env's Box bounds.

Outputs in ``out_dir``:
    ``episodes.csv``: one row per training episode: episode, steps (env steps so far),
        return, length, and every numeric entry of the episode's final ``info``, nested
        dicts flattened with dotted names (``reward_terms.r1``);
    ``tb/``: TensorBoard scalars (``episode/*``, ``train/*``, ``eval/*``);
    ``checkpoint.pt``: written atomically every ``checkpoint_every_episodes`` episodes and
        at the end, at an episode boundary: networks, targets, optimisers, the numpy and
        torch RNG states, the env's RNG, the counters and (optionally) the replay buffer;
    ``agent.pt``: the final agent (:meth:`TD3Agent.load` reads it).

``resume=True`` continues from ``checkpoint.pt``: with the buffer saved, the resumed run
is identical to one run straight through (same seed, CPU). A NaN or inf loss stops the
run with :class:`TrainingDivergedError`; no checkpoint is written after it, so the last
good one is kept.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from skytwin.agents import (
    CheckpointError,
    NonFiniteLossError,
    ReplayBuffer,
    TD3Agent,
    load_checkpoint,
    save_checkpoint,
)
from skytwin.agents.logbook import EpisodeCsv, flatten_numeric
from skytwin.config import ConfigError, _rng, _Validated

EnvFn = Callable[[], gym.Env]
CHECKPOINT, AGENT, CSV_NAME, TB_DIR = "checkpoint.pt", "agent.pt", "episodes.csv", "tb"


class TrainingDivergedError(RuntimeError):
    """A loss became NaN or inf; training stopped and the last good checkpoint is kept."""


@dataclass(frozen=True)
class RunConfig(_Validated):
    """How long to train and how often to evaluate, log and checkpoint."""

    total_steps: int = _rng(100_000, 1, 10**10)
    """Env steps to train for."""
    updates_per_step: int = _rng(1, 0, 1000)
    """TD3 updates after each env step once learning has started."""
    eval_every_steps: int = _rng(5_000, 0, 10**10)
    """Evaluate every this many env steps (0: only at the end)."""
    eval_episodes: int = _rng(5, 1, 10**6)
    """Deterministic episodes per evaluation."""
    eval_seed: int = _rng(1_000_000, 0, 2**31 - 1)
    """Evaluation episode i is reset with seed eval_seed + i."""
    checkpoint_every_episodes: int = _rng(10, 1, 10**9)
    """Write checkpoint.pt every this many training episodes."""
    checkpoint_buffer: bool = True
    """Include the replay buffer in checkpoints (needed for an exact resume)."""
    seed: int = _rng(0, 0, 2**31 - 1)
    """Seeds the first training reset and the numpy RNG (noise, random actions, sampling)."""
    log_every_updates: int = _rng(100, 1, 10**9)
    """Write the training losses to TensorBoard every this many updates."""
    threads: int | None = _rng(None, 1, 4096)
    """torch threads; None uses every core available to this process (never more)."""
    progress: bool = True
    """Show a tqdm progress bar."""

    def _check(self) -> None:
        for name in ("checkpoint_buffer", "progress"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"RunConfig.{name} = {getattr(self, name)!r} must be a bool")
        if self.threads is not None and not isinstance(self.threads, int):
            raise ConfigError(f"RunConfig.threads = {self.threads!r} must be an integer or None")


@dataclass(frozen=True)
class TrainResult:
    """What a training run produced."""

    steps: int
    """Env steps done."""
    episodes: int
    """Training episodes completed."""
    updates: int
    """TD3 (critic) updates done."""
    evaluations: tuple[tuple[int, float], ...]
    """(env step, mean evaluation return) of every evaluation."""
    out_dir: Path
    """Where episodes.csv, tb/, checkpoint.pt and agent.pt are."""
    wall_s: float
    """Wall-clock time of this call [s]."""

    @property
    def final_eval_return(self) -> float | None:
        """Mean return of the last evaluation, None if there was none."""
        return self.evaluations[-1][1] if self.evaluations else None


@dataclass
class _Counters:
    step: int = 0
    episode: int = 0
    evaluations: list[tuple[int, float]] = field(default_factory=list)


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def set_torch_threads(threads: int | None = None) -> int:
    """Set torch's intra-op threads to ``threads`` capped at the cores available."""
    n = min(threads or available_cores(), available_cores())
    torch.set_num_threads(n)
    return n


def to_env_action(action: np.ndarray, space: gym.spaces.Box) -> np.ndarray:
    """Map an action in [-1, 1]^A linearly onto the Box bounds of ``space``."""
    unit = (np.clip(action, -1.0, 1.0) + 1.0) / 2.0
    return (space.low + unit * (space.high - space.low)).astype(space.dtype)


def evaluate(agent: TD3Agent, env: gym.Env, episodes: int, seed: int) -> list[float]:
    """Returns of ``episodes`` deterministic episodes, episode i reset with seed + i."""
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            action = to_env_action(agent.act(obs), env.action_space)
            obs, reward, terminated, truncated, _ = env.step(action)
            total, done = total + float(reward), terminated or truncated
        returns.append(total)
    return returns


def _check_env(env: gym.Env, agent: TD3Agent) -> None:
    """Raise ValueError unless the env's spaces fit the agent."""
    space = env.action_space
    if not isinstance(space, gym.spaces.Box) or not np.all(np.isfinite(space.low + space.high)):
        raise ValueError(f"the env's action space must be a bounded Box, got {space!r}")
    if space.shape != agent.action_space.shape:
        raise ValueError(f"env actions {space.shape} != agent actions {agent.action_space.shape}")
    if env.observation_space.shape != agent.obs_space.shape:
        raise ValueError(
            f"env observations {env.observation_space.shape} != agent observations "
            f"{agent.obs_space.shape}"
        )


def _set_bitgen_state(state: dict[str, Any]) -> np.random.Generator:
    """A numpy Generator with a saved bit-generator state."""
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = state
    return np.random.Generator(bit_generator)


class _Run:
    """The state of one training run; :func:`train` drives it."""

    def __init__(
        self,
        env_fn: EnvFn,
        eval_env_fn: EnvFn | None,
        agent: TD3Agent,
        cfg: RunConfig,
        out_dir: Path,
        resume: bool,
    ) -> None:
        self.agent, self.cfg, self.out = agent, cfg, out_dir
        self.ckpt_path = out_dir / CHECKPOINT
        self.env = env_fn()
        self.eval_env = eval_env_fn() if eval_env_fn is not None else None
        _check_env(self.env, agent)
        self.buffer = ReplayBuffer(
            self.env.observation_space,
            self.env.action_space,
            agent.cfg.buffer_size,
            device=agent.device,
        )
        self.rng, self.counters = np.random.default_rng(cfg.seed), _Counters()
        self.resumed, self.last_ckpt_episode = resume, 0
        if resume:
            self._restore()
        self.csv = EpisodeCsv(out_dir / CSV_NAME, self.counters.episode if resume else None)
        purge = self.counters.step if resume else None
        self.writer = SummaryWriter(str(out_dir / TB_DIR), purge_step=purge)

    def checkpoint(self) -> None:
        """Write checkpoint.pt (call only at an episode boundary, before the reset)."""
        c = self.counters
        state = {
            "kind": "skytwin.train",
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict() if self.cfg.checkpoint_buffer else None,
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "env_rng": self.env.unwrapped.np_random.bit_generator.state,
            "counters": {"step": c.step, "episode": c.episode, "evaluations": c.evaluations},
            "run_cfg": dataclasses.asdict(self.cfg),
        }
        save_checkpoint(self.ckpt_path, state)
        self.last_ckpt_episode = c.episode

    def _restore(self) -> None:
        state = load_checkpoint(self.ckpt_path, required=("agent", "rng", "env_rng", "counters"))
        try:
            self.agent.load_state_dict(state["agent"])
            if state.get("buffer") is not None:
                self.buffer.load_state_dict(state["buffer"])
        except (KeyError, RuntimeError, ValueError) as err:
            raise CheckpointError(self.ckpt_path, f"does not fit this agent/env: {err}") from err
        self.rng = _set_bitgen_state(state["rng"])
        torch.set_rng_state(state["torch_rng"])
        self.env.unwrapped.np_random = _set_bitgen_state(state["env_rng"])
        c = state["counters"]
        self.counters = _Counters(c["step"], c["episode"], [tuple(e) for e in c["evaluations"]])
        self.last_ckpt_episode = self.counters.episode

    def reset(self) -> np.ndarray:
        """Reset the training env; only a fresh run's first reset is seeded."""
        first = not self.resumed and self.counters.episode == 0
        obs, _ = self.env.reset(seed=self.cfg.seed if first else None)
        return obs

    def choose_action(self, obs: np.ndarray) -> np.ndarray:
        """Uniform random before learning starts, else the noisy actor."""
        if self.counters.step < self.agent.cfg.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.agent.action_dim).astype(np.float32)
        return self.agent.explore(obs, self.rng)

    def learn(self) -> None:
        """``updates_per_step`` TD3 updates after every step past the random ones."""
        td3 = self.agent.cfg
        if self.counters.step <= td3.learning_starts or len(self.buffer) < td3.batch_size:
            return
        for _ in range(self.cfg.updates_per_step):
            try:
                info = self.agent.update(self.buffer.sample(td3.batch_size, self.rng))
            except NonFiniteLossError as err:
                raise TrainingDivergedError(self._diverged_text(err)) from err
            if self.agent.n_updates % self.cfg.log_every_updates == 0:
                for key, value in info.items():
                    self.writer.add_scalar(f"train/{key}", value, self.counters.step)

    def _diverged_text(self, err: Exception) -> str:
        kept = (
            f"the last good checkpoint {str(self.ckpt_path)!r} (episode "
            f"{self.last_ckpt_episode}) is kept"
            if self.ckpt_path.is_file()
            else "no checkpoint had been written yet"
        )
        return f"training stopped at env step {self.counters.step}: {err}; {kept}"

    def evaluate(self) -> None:
        """Deterministic evaluation on the eval env; logs the mean return."""
        if self.eval_env is None:
            return
        cfg = self.cfg
        returns = evaluate(self.agent, self.eval_env, cfg.eval_episodes, cfg.eval_seed)
        mean = float(np.mean(returns))
        self.counters.evaluations.append((self.counters.step, mean))
        self.writer.add_scalar("eval/mean_return", mean, self.counters.step)
        self.writer.add_scalar("eval/std_return", float(np.std(returns)), self.counters.step)

    def end_episode(self, ep_return: float, length: int, info: Mapping[str, Any]) -> None:
        """Log an episode (CSV, TensorBoard) and checkpoint when due."""
        c = self.counters
        c.episode += 1
        row = {"episode": c.episode, "steps": c.step, "return": ep_return, "length": length}
        row.update(flatten_numeric(info))
        self.csv.append(row)
        for key, value in row.items():
            if key not in ("episode", "steps"):
                self.writer.add_scalar(f"episode/{key}", value, c.step)
        if c.episode % self.cfg.checkpoint_every_episodes == 0:
            self.checkpoint()

    def close(self) -> None:
        self.writer.close()
        self.env.close()
        if self.eval_env is not None:
            self.eval_env.close()


def _loop(run: _Run, bar: tqdm) -> None:
    """Step the env until total_steps; the reset is lazy so checkpoints precede it."""
    c, cfg = run.counters, run.cfg
    obs, ep_return, length = None, 0.0, 0
    while c.step < cfg.total_steps:
        if obs is None:
            obs, ep_return, length = run.reset(), 0.0, 0
        action = run.choose_action(obs)
        next_obs, reward, terminated, truncated, info = run.env.step(
            to_env_action(action, run.env.action_space)
        )
        run.buffer.add(obs, action, float(reward), next_obs, terminated, truncated)
        c.step, ep_return, length, obs = c.step + 1, ep_return + float(reward), length + 1, next_obs
        bar.update(1)
        run.learn()
        if cfg.eval_every_steps and c.step % cfg.eval_every_steps == 0:
            run.evaluate()
        if terminated or truncated:
            run.end_episode(ep_return, length, info)
            bar.set_postfix(episode=c.episode, ret=f"{ep_return:.1f}", refresh=False)
            obs = None
    if obs is None and run.last_ckpt_episode != c.episode:
        run.checkpoint()  # the run ended on an episode boundary: make it resumable there


def train(
    env_fn: EnvFn,
    eval_env_fn: EnvFn | None,
    agent: TD3Agent,
    run_cfg: RunConfig,
    out_dir: str | Path,
    resume: bool = False,
) -> TrainResult:
    """Train ``agent`` in place on envs made by ``env_fn`` (see the module docstring).

    Args:
        env_fn: makes the training env (Box observations and bounded Box actions).
        eval_env_fn: makes the separate evaluation env; None skips evaluation.
        agent: the agent to train (its ``cfg`` holds the TD3 hyper-parameters).
        run_cfg: run length, evaluation, logging and checkpoint settings.
        out_dir: output folder, created if needed.
        resume: continue from ``out_dir/checkpoint.pt``.

    Raises:
        CheckpointError: resume=True and the checkpoint is missing, corrupt or does
            not fit the agent.
        FileExistsError: resume=False but ``out_dir`` already holds a checkpoint.
        TrainingDivergedError: a loss became NaN or inf.
    """
    start, out = time.perf_counter(), Path(out_dir)
    if not resume and (out / CHECKPOINT).exists():
        raise FileExistsError(
            f"{out} already holds a run ({CHECKPOINT}); pass resume=True to continue it "
            "or choose another out_dir"
        )
    out.mkdir(parents=True, exist_ok=True)
    set_torch_threads(run_cfg.threads)
    run = _Run(env_fn, eval_env_fn, agent, run_cfg, out, resume)
    bar = tqdm(
        total=run_cfg.total_steps,
        initial=run.counters.step,
        unit="step",
        disable=not run_cfg.progress,
        dynamic_ncols=True,
    )
    try:
        _loop(run, bar)
        if not run.counters.evaluations or run.counters.evaluations[-1][0] != run.counters.step:
            run.evaluate()
        agent.save(out / AGENT)
    finally:
        bar.close()
        run.close()
    c = run.counters
    return TrainResult(
        c.step, c.episode, agent.n_updates, tuple(c.evaluations), out, time.perf_counter() - start
    )
