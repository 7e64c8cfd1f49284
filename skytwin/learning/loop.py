"""A resumable training run on any Gymnasium env (the Pendulum benchmark, the tests).

:func:`train` is a :class:`skytwin.learning.driver.TrainingRun` on the env that
``env_fn`` makes, the same driver that ``skytwin.learning.method_run`` runs for the
methods of the registry: the same schedule, checkpoint format, resume and logs. What
this kind of run adds: evaluation by mean return on a separate env, and the final actor
as ``policy.pt``.

It runs the paper's Algorithm 2 loop: uniform random actions for the first
``td3.learning_starts`` steps, then the actor's action plus Gaussian exploration noise;
``updates_per_step`` TD3 updates after every env step past ``learning_starts``; a
deterministic evaluation on the separate env after the episode that reaches each
multiple of ``eval_every_steps`` steps (episodes seeded ``eval_seed``, ``eval_seed + 1``,
..., the same ones every time) and at the end.

Actions: the agent acts in [-1, 1]^A, mapped linearly onto the env's Box bounds.

Outputs in ``out_dir``: the run-folder layout of ``skytwin.agents.logbook`` (the same
as a method's run): ``train.csv`` (one row per episode), ``eval.csv`` (one row per
evaluation: step, mean and std of the returns), ``tb/``, ``checkpoint.pt`` (every
``checkpoint_every_episodes`` episodes and at the end; the replay buffer in it unless
``checkpoint_buffer`` is off) and ``policy.pt`` (the final actor).

``resume=True`` continues from ``checkpoint.pt``: with the buffer saved, the resumed run
is identical to one run straight through (same seed, CPU). A NaN or inf loss stops the
run with :class:`~skytwin.learning.learner.TrainingDivergedError`; the last good
checkpoint is kept.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from skytwin.agents import CheckpointError, TD3Agent, load_checkpoint, save_policy
from skytwin.agents.logbook import CHECKPOINT, POLICY
from skytwin.config import ConfigError, Validated
from skytwin.config import ranged as _rng
from skytwin.learning.driver import Schedule, TrainingRun, drive
from skytwin.learning.learner import Learner, to_env_action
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


class _EnvRun(TrainingRun):
    """A run on any Gymnasium env: evaluation returns, the final actor shipped."""

    def __init__(
        self,
        env_fn: EnvFn,
        eval_env_fn: EnvFn | None,
        agent: TD3Agent,
        cfg: RunConfig,
        out: Path,
    ) -> None:
        self.cfg = cfg
        env = env_fn()
        self.eval_env = eval_env_fn() if eval_env_fn is not None else None
        rng = np.random.default_rng(cfg.seed)
        learner = Learner(env, agent, rng, updates_per_step=cfg.updates_per_step)
        schedule = Schedule(
            steps=cfg.total_steps,
            checkpoint_every=cfg.checkpoint_every_episodes,
            eval_every_steps=cfg.eval_every_steps if self.eval_env is not None else 0,
            progress=cfg.progress,
            validate_at_end=self.eval_env is not None,
        )
        identity = {"env": env.spec.id if env.spec else type(env).__name__, "seed": cfg.seed}
        super().__init__(env, agent, learner, schedule, out, identity)

    def first_seed(self) -> int | None:
        return self.cfg.seed

    def stores_buffer(self) -> bool:
        return self.cfg.checkpoint_buffer

    def validate(self) -> tuple[dict[str, Any], tuple]:
        """Deterministic episodes on the eval env; scored by their mean return."""
        cfg = self.cfg
        returns = evaluate(self.agent, self.eval_env, cfg.eval_episodes, cfg.eval_seed)
        mean = float(np.mean(returns))
        row = {"step": self.learner.step, "return_mean": mean, "return_std": float(np.std(returns))}
        return row, (mean,)

    def close(self) -> None:
        self.env.close()
        if self.eval_env is not None:
            self.eval_env.close()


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
    state = (
        load_checkpoint(out / CHECKPOINT, required=("agent", "rng", "env_rng", "counters"))
        if resume
        else None
    )
    out.mkdir(parents=True, exist_ok=True)
    set_torch_threads(run_cfg.threads)
    run = _EnvRun(env_fn, eval_env_fn, agent, run_cfg, out)
    try:
        if state is not None:
            _check_identity(state, run, out)
            run.restore(state)
        drive(run)
        save_policy(agent, out / POLICY, {"run": dataclasses.asdict(run_cfg)})
    finally:
        run.close()
    c, step = run.counters, run.learner.step
    evaluations = tuple((int(e[0]), float(e[1])) for e in c.evaluations)
    return TrainResult(
        step, c.episode, agent.n_updates, evaluations, out, time.perf_counter() - start
    )


def _check_identity(state: dict[str, Any], run: _EnvRun, out: Path) -> None:
    """Refuse to resume a run of another env or seed (older checkpoints hold none)."""
    saved = state.get("identity")
    if saved is not None and saved != run.identity:
        raise CheckpointError(
            out / CHECKPOINT, f"is a run of {saved}, not of {run.identity}: another out_dir"
        )
