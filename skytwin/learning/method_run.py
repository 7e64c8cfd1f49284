"""Train one learned method of the registry and ship its policy (``skytwin train``).

A method's run is a :class:`skytwin.learning.driver.TrainingRun` (the one training
driver: schedule, time cap, checkpoint format, logs); this module says what it trains
on, how it validates and what it records.

Each episode runs on a freshly generated city and GUs (the DT's virtual environments):
the env's ``reset()`` draws them from its own ``np_random`` stream, seeded once by the
training seed, never through ``scene_from_seed``; so the held-out evaluation cities
(``scene_from_seed(cfg, 10**6 + i)``) and the mission cities (``2 * 10**6 + s``) are
never trained on. Periodic validation flies ``VALIDATION_EPISODES`` cities of
``scene_from_seed(cfg, 3 * 10**6 + j)``, also disjoint from the evaluation set, and the
policy with the best validation score (completion rate, then mean return) is kept as
``policy.pt``; ``policy_last.pt`` holds the latest one.

The run folder has the layout of ``skytwin.agents.logbook`` (``train.csv``,
``eval.csv`` one row per validation, ``tb/``, ``checkpoint.pt`` in the driver's format,
with the replay buffer when it is small; ``policy.pt``), plus
``policy_last.pt`` and ``policy.json`` (config, seed, steps, episodes, wall time).
``resume`` continues from ``checkpoint.pt``; without a stored buffer the buffer
refills for ``REFILL_STEPS`` steps with the current policy before updates go on.

``train_freq`` = k means one gradient update every k env steps (1 is the paper's); we
use k > 1 for the conv presets, whose updates dominate the CPU time. ``utd`` says the
same as a ratio: gradient updates per env step (1 / k; None: ``1 / train_freq``).

``envs`` = N > 1 trains on ``skytwin.env.factory.make_vec_env``'s N missions stepped together
(:meth:`skytwin.learning.learner.Learner.vector_step`): a vector step counts N env steps,
stores the transitions of the missions that flew (a mission's reset step after its end
stores none) and takes ``N x utd`` updates (fractions carried over), with the batch
``VECTOR_BATCH`` and the ratio ``VECTOR_UTD`` unless given (the same gradient samples per
env step as one env at batch 256, in larger, faster updates: benchmarks/td3_update.py).
Episodes are logged as they end, in the order they end; validation and checkpoints come
after the episode that makes their count; the episodes in flight at the step budget are
cut and not logged, and a run ends at the first multiple of N at or past ``steps``. A
resumed N > 1 run continues from the checkpoint's networks, buffer and streams on fresh
cities (the missions in flight at the checkpoint are not resumed, so it is not the run
straight through). Methods with a teacher (it acts on one env) and what the batched env
does not cover (residual actions, the maps-veto state, noisy sensing) are refused.
Mixed obstacle ratios (``train_obstacle_ratio``) are the batched env's
``obstacle_ratio_range`` reset option, applied at its autoresets too.

A run ends at ``spec.steps`` or, earlier, at ``spec.max_minutes`` of wall time (counted
over the whole run, resumed parts included); ``policy.json``'s ``stopped_by`` says which
(``"steps"`` or ``"max_minutes"``), and :func:`outcome` says it in one line, with whether
any validation ran and how to go on. The progress bar shows the latest episode return
and the last validation, and its rate (so its ETA) restarts when the updates begin.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.agents.checkpoint import save_policy
from skytwin.agents.logbook import CHECKPOINT, POLICY, RunLock, RunLockedError
from skytwin.config import Config, to_dict
from skytwin.learning.driver import Schedule, TrainingRun, drive
from skytwin.learning.learner import Learner, TrainingError
from skytwin.learning.resume import (
    check_envs,
    check_resume,
    check_steps,
    resume_state,
    resumed_spec,
    run_identity,
    saved_identity,
)
from skytwin.learning.spec import RunSpec, td3_config
from skytwin.methods import Method
from skytwin.seeds import split_base
from skytwin.threads import set_torch_threads

VALIDATION_EPISODES = 10
REFILL_STEPS = 1000
MAX_STORED_BUFFER_BYTES = 600 * 1024**2


class TrainingInterruptedError(TrainingError):
    """The run was stopped (Ctrl-C); the message says where its checkpoint is."""


class _MethodRun(TrainingRun):
    """A run of one learned method: validation cities, the best policy, the record."""

    def __init__(self, method: Method, spec: RunSpec, out: Path, cfg: Config) -> None:
        from skytwin.env.factory import make_env, make_vec_env

        set_torch_threads(spec.threads)
        self.method, self.spec, self.cfg = method, spec, cfg
        self.on_policy = method.algo == "ppo"
        vector = spec.envs > 1 or self.on_policy  # PPO steps the batched env, even of 1
        env = make_vec_env(method, cfg, spec.envs) if vector else make_env(method, cfg)
        self.eval_env = make_env(method, cfg)
        space, act = self.eval_env.observation_space, self.eval_env.action_space  # one env's
        rng = np.random.default_rng(spec.seed)
        if self.on_policy:
            agent, learner = self._ppo(env, space, act, rng)
        else:
            agent, learner = self._off_policy(env, space, act, rng)
        schedule = Schedule(
            steps=spec.steps,
            checkpoint_every=spec.checkpoint_every,
            eval_every_episodes=0 if spec.eval_every_minutes else spec.eval_every,
            eval_every_minutes=spec.eval_every_minutes or 0.0,
            max_minutes=spec.max_minutes,
            validate_at_end=spec.eval_every_minutes is not None,  # its last minute too
        )
        super().__init__(env, agent, learner, schedule, out, run_identity(method, spec, cfg))
        if not vector:
            env.reset(seed=spec.seed)  # seeds the env's scene stream once
        self.resumed_changes: list[str] = []

    def _off_policy(self, env: Any, space: Any, act: Any, rng: np.random.Generator) -> tuple:
        """TD3 (or DDPG) and the off-policy :class:`Learner`."""
        from skytwin.agents.policies import teacher_policy
        from skytwin.agents.td3 import TD3Agent

        spec = self.spec
        self.hyper = td3_config(self.method, spec, self.cfg)
        agent = TD3Agent(space, act, self.hyper, preset=spec.preset, seed=spec.seed,
                         compile_networks=spec.compile_networks)  # fmt: skip
        learner = Learner(env, agent, rng, train_freq=spec.train_freq,
                          teacher=teacher_policy(self.method), utd=spec.rate)  # fmt: skip
        return agent, learner

    def _ppo(self, env: Any, space: Any, act: Any, rng: np.random.Generator) -> tuple:
        """PPO (``skytwin.agents.ppo``, its defaults) and the on-policy learner."""
        from skytwin.agents.ppo import PPOAgent, PPOConfig
        from skytwin.learning.ppo import PPOLearner

        self.hyper = PPOConfig()
        agent = PPOAgent(space, act, self.hyper, preset=self.spec.preset, seed=self.spec.seed)
        return agent, PPOLearner(env, agent, rng, self.spec.steps)

    # -- the hooks of TrainingRun --------------------------------------------------------
    @property
    def loss_columns(self) -> tuple[str, ...]:
        if self.on_policy:
            return ("critic_loss", "actor_loss", "entropy", "approx_kl")
        return super().loss_columns

    @property
    def warmup_steps(self) -> int:
        return 0 if self.on_policy else self.hyper.learning_starts

    def first_seed(self) -> int | None:
        return self.spec.seed if self.vector else None  # one env: seeded in __init__

    def episode_options(self) -> dict[str, Any] | None:
        return training_scene(self.method, self.env.unwrapped)

    def vector_options(self) -> dict[str, Any] | None:
        ratio = self.method.train_obstacle_ratio
        return None if ratio is None else {"obstacle_ratio_range": ratio}

    def stores_buffer(self) -> bool:
        return not self.on_policy and self.learner.buffer.nbytes <= MAX_STORED_BUFFER_BYTES

    def restore(self, state: dict[str, Any]) -> bool:
        """Continue from a checkpoint; without a stored buffer, refill it first."""
        had_buffer = super().restore(state)
        if not had_buffer:
            self.learner.refill_until = self.learner.step + REFILL_STEPS
        return had_buffer

    def on_checkpoint(self) -> None:
        save_policy(self.agent, self.out / "policy_last.pt", self.meta())

    def on_best(self) -> None:
        save_policy(self.agent, self.out / POLICY, self.meta())

    def validation_text(self, row: dict[str, Any]) -> str:
        return f"{row['completion_rate']:.0%} completed"

    def validate(self) -> tuple[dict[str, Any], tuple]:
        """Deterministic flights on the validation cities; scored (completion, return)."""
        from skytwin.agents.policies import AgentPolicy
        from skytwin.evaluate import aggregate
        from skytwin.rollout import fly
        from skytwin.world.city import scene_from_seed

        policy = AgentPolicy(self.agent.stem, self.agent.actor, self.agent.obs_space.shape, {})
        rows = []
        for j in range(VALIDATION_EPISODES):
            seed = split_base("validation", self.cfg.mission.seed_block) + j
            rows.append(fly(self.eval_env, policy, scene_from_seed(self.cfg, seed), seed=seed))
        agg = aggregate(rows)
        return agg, (agg["completion_rate"], agg["return_mean"])

    def meta(self) -> dict[str, Any]:
        """The JSON record of how the policy was trained."""
        c = self.counters
        return {
            "method": self.method.name,
            "algo": self.method.algo,
            "shield": self.method.shield,
            "state": self.method.state,
            "run": self.spec.record(),
            ("ppo" if self.on_policy else "td3"): dataclasses.asdict(self.hyper),
            "seed": self.spec.seed,
            "steps": self.learner.step,
            "episodes": c.episode,
            "updates": self.agent.n_updates,
            "wall_time_s": round(c.wall_s, 1),
            "best_validation": _best_validation(c.best_score),
            "config": to_dict(self.cfg),
            "torch_threads": self.spec.threads,
        } | ({"resumed_with_changes": self.resumed_changes} if self.resumed_changes else {})

    def close(self) -> None:
        self.env.close()
        self.eval_env.close()


def training_scene(method: Method, env: Any) -> dict[str, Any] | None:
    """Reset options for a training episode of ``method`` on ``env`` (unwrapped).

    None: the env draws a city of its config. For a method with
    ``train_obstacle_ratio`` (low, high): a city whose obstacle ratio is drawn uniformly
    from it, all from the env's own ``np_random`` stream (so a resumed run draws the
    same cities).
    """
    if method.train_obstacle_ratio is None:
        return None
    from skytwin.env.lawn import mixed_scene

    return {"scene": mixed_scene(env.cfg, method.train_obstacle_ratio, env.np_random)}


def _best_validation(score: tuple) -> dict[str, float] | None:
    """The best validation score as JSON (None before any validation: no -Infinity)."""
    if not all(math.isfinite(v) for v in score):
        return None
    return {"completion_rate": score[0], "return_mean": score[1]}


def train_method(
    method: Method,
    spec: RunSpec,
    out: str | Path,
    resume: bool = False,
    cfg: Config | None = None,
    allow_changes: bool = False,
) -> dict[str, Any]:
    """Train ``method`` for ``spec.steps`` env steps (or ``spec.max_minutes``) into ``out``.

    Args:
        method: a learned registry entry.
        spec: the run's size and schedule.
        out: the run folder (created).
        resume: continue from ``out/checkpoint.pt``; the run must be of ``method`` and,
            unless ``allow_changes``, of the same seed and config.
        cfg: the world config (default: the paper's).
        allow_changes: resume even with another seed or config (the changes are
            recorded as ``resumed_with_changes``).

    Returns:
        The record written to ``out/policy.json``, with ``policy`` (its path).

    Raises:
        TrainingError: a missing, corrupt or mismatched checkpoint on resume, or a
            non-finite loss; :class:`TrainingInterruptedError` on Ctrl-C (after a checkpoint).
    """
    from skytwin.outputs import named, prepare_dir

    cfg = cfg or Config()
    changes: list[str] = []
    out = named(out)
    if out.exists():
        prepare_dir(out)  # an existing file or unwritable folder: refused, nothing created
    state = resume_state(out) if resume else None
    if state is not None:
        now = run_identity(method, spec, cfg)
        changes = check_resume(saved_identity(state, out), now, out, allow_changes)
    elif (out / CHECKPOINT).exists():
        raise TrainingError(f"{out} already holds a run; pass --resume or choose another --out")
    check_steps(method, spec, cfg, state, out)
    check_envs(method, spec, cfg, state, out)
    out = prepare_dir(out)  # every check passed: only now is the folder made
    if state is not None:
        spec = resumed_spec(spec, state)
    try:
        with RunLock(out):
            return _train_locked(method, spec, out, cfg, state, changes)
    except RunLockedError as err:
        raise TrainingError(str(err)) from None


def _train_locked(method, spec, out: Path, cfg: Config, state, changes) -> dict[str, Any]:
    from skytwin.agents.checkpoint import CheckpointError

    run = _MethodRun(method, spec, out, cfg)
    if state is not None:
        try:
            run.restore(state)
        except CheckpointError as err:
            run.close()
            raise TrainingError(f"cannot resume: {err}") from None
        run.resumed_changes = changes
    try:
        drive(run)
    except KeyboardInterrupt:
        raise TrainingInterruptedError(_interrupted(run, out)) from None
    finally:
        run.close()
    if not (out / POLICY).exists():
        save_policy(run.agent, out / POLICY, run.meta())
    stopped_by = "steps" if run.learner.step >= spec.steps else "max_minutes"
    record = run.meta() | {"policy": str(out / POLICY), "stopped_by": stopped_by}
    (out / "policy.json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return record


def outcome(record: dict[str, Any], out: str | Path) -> str:
    """One line on a finished :func:`train_method`: trained, or stopped by the time cap.

    A capped run says how far it got, whether validation ran (``policy.pt`` is the last
    policy, not a validated one, when none did) and how to go on.
    """
    done = (
        f"{record['episodes']} episodes, {record['wall_time_s'] / 60:.1f} min; "
        f"policy {record['policy']}"
    )
    if record.get("stopped_by") != "max_minutes":
        return f"trained {record['method']}: {record['steps']} steps, {done}"
    steps, total = record["steps"], record["run"]["steps"]
    best = record["best_validation"]
    validation = (
        "no validation ran (best_validation null: policy.pt is the last policy)"
        if best is None
        else f"best validation {best['completion_rate']:.0%} completed"
    )
    return (
        f"{record['method']}: stopped by --max-minutes after {steps} of {total} steps "
        f"({100 * steps / total:.1f} %), {done}; {validation}; resume with: "
        f"{_resume_command(record['method'], out, total)} (the cap counts the whole run: "
        "leave --max-minutes out or raise it)"
    )


def _resume_command(method: str, out: str | Path, steps: int) -> str:
    return f"skytwin train --method {method} --out {out} --steps {steps} --resume"


def _interrupted(run: _MethodRun, out: Path) -> str:
    """Checkpoint an interrupted run if it moved since the last one; say how to go on."""
    if run.learner.step > run.checkpointed_step:
        run.checkpoint()
    return (
        f"interrupted at step {run.learner.step}; checkpoint {out / 'checkpoint.pt'} "
        f"(step {run.checkpointed_step}); go on with: "
        f"{_resume_command(run.method.name, out, run.spec.steps)}"
    )
