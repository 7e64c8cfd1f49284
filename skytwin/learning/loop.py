"""A resumable training run on any Gymnasium env, over the one loop of ``learner.py``.

:class:`skytwin.learning.learner.Learner` is the loop every training in skytwin runs
(act, store the agent's input, learn, cut at the step budget); it is driven by
:func:`train` here (any Gymnasium env: the Pendulum benchmark, the tests) and by
``skytwin.learning.method_run`` (the methods of the registry: validation cities, the
best policy, shipping).

:func:`train` runs the paper's Algorithm 2 loop: uniform random actions for the first
``td3.learning_starts`` steps, then the actor's action plus Gaussian exploration noise;
``updates_per_step`` TD3 updates after every env step past ``learning_starts``; a
deterministic evaluation on a separate env every ``eval_every_steps`` steps (episodes
seeded ``eval_seed``, ``eval_seed + 1``, ..., the same ones every time) and at the end.

Actions: the agent acts in [-1, 1]^A, mapped linearly onto the env's Box bounds.

Outputs in ``out_dir``: the run-folder layout of ``skytwin.agents.logbook`` (the same
as a method's run): ``train.csv`` (one row per episode), ``eval.csv`` (one row per
evaluation: mean and std of the returns), ``tb/``, ``checkpoint.pt`` (written
atomically every ``checkpoint_every_episodes`` episodes and at the end, at an episode
boundary: networks, targets, optimisers, the numpy and torch RNG states, the env's
RNG, the counters and, optionally, the replay buffer) and ``policy.pt`` (the final
actor).

``resume=True`` continues from ``checkpoint.pt``: with the buffer saved, the resumed run
is identical to one run straight through (same seed, CPU). A NaN or inf loss stops the
run with :class:`TrainingDivergedError`; no checkpoint is written after it, so the last
good one is kept.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from skytwin.agents import (
    CheckpointError,
    NonFiniteLossError,
    TD3Agent,
    load_checkpoint,
    save_checkpoint,
    save_policy,
)
from skytwin.agents.logbook import (
    CHECKPOINT,
    EVAL_CSV,
    POLICY,
    TRAIN_CSV,
    RunLog,
    episode_row,
)
from skytwin.config import ConfigError, Validated
from skytwin.config import ranged as _rng
from skytwin.learning.learner import Learner, TrainingDivergedError, to_env_action
from skytwin.threads import set_torch_threads

EnvFn = Callable[[], gym.Env]


@dataclass(frozen=True)
class RunConfig(Validated):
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
    """The run folder (train.csv, eval.csv, tb/, checkpoint.pt, policy.pt)."""
    wall_s: float
    """Wall-clock time of this call [s]."""

    @property
    def final_eval_return(self) -> float | None:
        """Mean return of the last evaluation, None if there was none."""
        return self.evaluations[-1][1] if self.evaluations else None


@dataclass
class _Counters:
    episode: int = 0
    evaluations: list[tuple[int, float]] = field(default_factory=list)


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


class _Run:
    """The state of one generic training run; :func:`train` drives it."""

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
        rng = np.random.default_rng(cfg.seed)
        self.learner = Learner(self.env, agent, rng, updates_per_step=cfg.updates_per_step)
        self.counters = _Counters()
        self.resumed, self.last_ckpt_episode = resume, 0
        if resume:
            self._restore()
        keep = self.counters.episode if resume else None
        self.log = RunLog(out_dir, keep, self.learner.step if resume else None)

    def checkpoint(self) -> None:
        """Write checkpoint.pt (call only at an episode boundary, before the reset)."""
        c = self.counters
        state = {
            "kind": "skytwin.learning.loop",
            **self.learner.state(with_buffer=self.cfg.checkpoint_buffer),
            "counters": {
                "step": self.learner.step,
                "episode": c.episode,
                "evaluations": c.evaluations,
            },
            "run_cfg": dataclasses.asdict(self.cfg),
        }
        save_checkpoint(self.ckpt_path, state)
        self.last_ckpt_episode = c.episode

    def _restore(self) -> None:
        state = load_checkpoint(self.ckpt_path, required=("agent", "rng", "env_rng", "counters"))
        c = state["counters"]
        try:
            self.learner.restore(state, c["step"])
        except (KeyError, RuntimeError, ValueError) as err:
            raise CheckpointError(self.ckpt_path, f"does not fit this agent/env: {err}") from err
        self.counters = _Counters(c["episode"], [tuple(e) for e in c["evaluations"]])
        self.last_ckpt_episode = self.counters.episode

    def on_step(self, losses: dict[str, float], bar: tqdm) -> None:
        """After every env step: progress, loss scalars, evaluation when due."""
        bar.update(1)
        step = self.learner.step
        if losses and self.agent.n_updates % self.cfg.log_every_updates == 0:
            for key, value in losses.items():
                self.log.scalar(f"loss/{key}", value, step)
        if self.cfg.eval_every_steps and step % self.cfg.eval_every_steps == 0:
            self.evaluate()

    def _diverged_text(self, err: Exception) -> str:
        kept = (
            f"the last good checkpoint {str(self.ckpt_path)!r} (episode "
            f"{self.last_ckpt_episode}) is kept"
            if self.ckpt_path.is_file()
            else "no checkpoint had been written yet"
        )
        return f"training stopped at env step {self.learner.step}: {err}; {kept}"

    def evaluate(self) -> None:
        """Deterministic evaluation on the eval env; logs the mean return."""
        if self.eval_env is None:
            return
        cfg, step = self.cfg, self.learner.step
        returns = evaluate(self.agent, self.eval_env, cfg.eval_episodes, cfg.eval_seed)
        mean = float(np.mean(returns))
        self.counters.evaluations.append((step, mean))
        row = {"episode": self.counters.episode, "step": step, "return_mean": mean}
        self.log.write(EVAL_CSV, row | {"return_std": float(np.std(returns))}, step)

    def end_episode(self, ep_return: float, length: int, info: Mapping[str, Any]) -> None:
        """Log an episode (CSV, TensorBoard) and checkpoint when due."""
        c, step = self.counters, self.learner.step
        c.episode += 1
        row = episode_row(c.episode, step, ep_return, length, self.agent.n_updates, info)
        self.log.write(TRAIN_CSV, row, step)
        if c.episode % self.cfg.checkpoint_every_episodes == 0:
            self.checkpoint()

    def close(self) -> None:
        self.log.close()
        self.env.close()
        if self.eval_env is not None:
            self.eval_env.close()


def _loop(run: _Run, bar: tqdm) -> None:
    """Episodes until ``total_steps`` (the last one cut there); checkpoints at their ends."""
    c, cfg, learner = run.counters, run.cfg, run.learner
    while learner.step < cfg.total_steps:
        first = not run.resumed and c.episode == 0  # only a fresh run's first reset is seeded
        try:
            ep = learner.episode(
                seed=cfg.seed if first else None,
                stop_at=cfg.total_steps,
                on_step=lambda losses: run.on_step(losses, bar),
            )
        except NonFiniteLossError as err:
            raise TrainingDivergedError(run._diverged_text(err)) from err
        run.end_episode(ep.ret, ep.length, ep.info)
        bar.set_postfix(episode=c.episode, ret=f"{ep.ret:.1f}", refresh=False)
    if run.last_ckpt_episode != c.episode:
        run.checkpoint()  # make the run resumable where it ended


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
        initial=run.learner.step,
        unit="step",
        disable=not run_cfg.progress,
        dynamic_ncols=True,
    )
    try:
        _loop(run, bar)
        if not run.counters.evaluations or run.counters.evaluations[-1][0] != run.learner.step:
            run.evaluate()
        save_policy(agent, out / POLICY, {"run": dataclasses.asdict(run_cfg)})
    finally:
        bar.close()
        run.close()
    c, step = run.counters, run.learner.step
    return TrainResult(
        step, c.episode, agent.n_updates, tuple(c.evaluations), out, time.perf_counter() - start
    )
