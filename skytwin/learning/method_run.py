"""Train one learned method of the registry and ship its policy (``skytwin train``).

Each episode runs on a freshly generated city and GUs (the DT's virtual environments):
the env's ``reset()`` draws them from its own ``np_random`` stream, seeded once by the
training seed, never through ``scene_from_seed``; so the held-out evaluation cities
(``scene_from_seed(cfg, 10**6 + i)``) and the mission cities (``2 * 10**6 + s``) are
never trained on. Periodic validation flies ``VALIDATION_EPISODES`` cities of
``scene_from_seed(cfg, 3 * 10**6 + j)``, also disjoint from the evaluation set, and the
policy with the best validation score (completion rate, then mean return) is kept as
``policy.pt``; ``policy_last.pt`` holds the latest one.

The run folder has the layout of ``skytwin.agents.logbook`` (``train.csv`` with the
last update's losses and the wall time added, ``eval.csv`` one row per validation,
``tb/``, ``checkpoint.pt``: networks, targets, optimisers, rng states, counters, the
env's rng and, when it is small, the replay buffer; ``policy.pt``), plus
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
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.agents.checkpoint import save_checkpoint, save_policy
from skytwin.agents.logbook import (
    CHECKPOINT,
    EVAL_CSV,
    POLICY,
    TRAIN_CSV,
    RunLock,
    RunLockedError,
    RunLog,
    episode_row,
)
from skytwin.config import Config, to_dict
from skytwin.learning.learner import Learner, TrainingDivergedError, TrainingError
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


@dataclass
class _Counters:
    episode: int = 0
    wall_s: float = 0.0
    best_score: tuple = (-math.inf, -math.inf)


class _Run:
    """The live state of one training run."""

    def __init__(self, method: Method, spec: RunSpec, out: Path, cfg: Config) -> None:
        from skytwin.agents.policies import teacher_policy
        from skytwin.agents.td3 import TD3Agent
        from skytwin.env.factory import make_env, make_vec_env

        set_torch_threads(spec.threads)
        self.method, self.spec, self.out, self.cfg = method, spec, out, cfg
        vector = spec.envs > 1
        self.env = make_vec_env(method, cfg, spec.envs) if vector else make_env(method, cfg)
        self.eval_env = make_env(method, cfg)
        self.td3 = td3_config(method, spec, cfg)
        space, act = self.eval_env.observation_space, self.eval_env.action_space  # one env's
        self.agent = TD3Agent(
            space,
            act,
            self.td3,
            preset=spec.preset,
            seed=spec.seed,
            compile_networks=spec.compile_networks,
        )
        rng = np.random.default_rng(spec.seed)
        teacher = teacher_policy(method)
        self.learner = Learner(
            self.env, self.agent, rng, train_freq=spec.train_freq, teacher=teacher, utd=spec.rate
        )
        if not vector:
            self.env.reset(seed=spec.seed)  # seeds the env's scene stream once
        self.counters = _Counters()
        self.checkpointed_step = 0
        self.resumed_changes: list[str] = []

    # -- checkpoints -------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """The whole run state for ``checkpoint.pt``."""
        small = self.learner.buffer.nbytes <= MAX_STORED_BUFFER_BYTES
        return {
            "identity": run_identity(self.method, self.spec, self.cfg),
            "envs": self.spec.envs,
            **self.learner.state(with_buffer=small),
            "counters": {"step": self.learner.step, **dataclasses.asdict(self.counters)},
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state`; without a stored buffer, refill it first."""
        c = state["counters"]
        had_buffer = self.learner.restore(state, c["step"])
        self.counters = _Counters(c["episode"], c["wall_s"], tuple(c["best_score"]))
        self.checkpointed_step = self.learner.step
        if not had_buffer:
            self.learner.refill_until = self.learner.step + REFILL_STEPS

    def checkpoint(self) -> None:
        """Write ``checkpoint.pt`` and ``policy_last.pt`` atomically."""
        save_checkpoint(self.out / CHECKPOINT, self.state())
        save_policy(self.agent, self.out / "policy_last.pt", self.meta())
        self.checkpointed_step = self.learner.step

    def meta(self) -> dict[str, Any]:
        """The JSON record of how the policy was trained."""
        c = self.counters
        return {
            "method": self.method.name,
            "algo": self.method.algo,
            "shield": self.method.shield,
            "state": self.method.state,
            "run": self.spec.record(),
            "td3": dataclasses.asdict(self.td3),
            "seed": self.spec.seed,
            "steps": self.learner.step,
            "episodes": c.episode,
            "updates": self.agent.n_updates,
            "wall_time_s": round(c.wall_s, 1),
            "best_validation": _best_validation(c.best_score),
            "config": to_dict(self.cfg),
            "torch_threads": self.spec.threads,
        } | ({"resumed_with_changes": self.resumed_changes} if self.resumed_changes else {})

    # -- training --------------------------------------------------------------------
    def begin(self, resumed: bool) -> None:
        """Start the N missions of a vector run (seeded on a fresh run; none for one env)."""
        if self.spec.envs == 1:
            return
        ratio = self.method.train_obstacle_ratio
        options = None if ratio is None else {"obstacle_ratio_range": ratio}
        self.learner.start(seed=None if resumed else self.spec.seed, options=options)

    def advance(self) -> list[tuple[dict[str, Any], dict[str, float]]]:
        """The episodes that end next: one episode of one env, or one vector step's."""
        if self.spec.envs == 1:
            return [self.episode()]
        from skytwin.agents.td3 import NonFiniteLossError

        try:
            episodes = self.learner.vector_step()
        except NonFiniteLossError as err:
            raise TrainingDivergedError(f"{err}; the last good checkpoint is kept") from err
        return [self._row(ep) for ep in episodes]

    def _row(self, ep: Any) -> tuple[dict[str, Any], dict[str, float]]:
        """An ended episode's CSV row (counted) and its last losses."""
        self.counters.episode += 1
        info = {k: v for k, v in ep.info.items() if k != "episode_metrics"}  # also top-level
        row = episode_row(
            self.counters.episode, self.learner.step, ep.ret, ep.length, self.agent.n_updates, info
        )
        return row, ep.losses

    def episode(self) -> tuple[dict[str, Any], dict[str, float]]:
        """One training episode on a fresh city; its CSV row and its last losses.

        The episode is :meth:`skytwin.learning.learner.Learner.episode`, cut at the run's steps.
        """
        from skytwin.agents.td3 import NonFiniteLossError

        options = training_scene(self.method, self.env.unwrapped)
        try:
            ep = self.learner.episode(options=options, stop_at=self.spec.steps)
        except NonFiniteLossError as err:
            raise TrainingDivergedError(f"{err}; the last good checkpoint is kept") from err
        return self._row(ep)

    def validate(self) -> dict[str, float]:
        """Deterministic flights on the validation cities; keeps the best policy."""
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
        score = (agg["completion_rate"], agg["return_mean"])
        if score >= self.counters.best_score:
            self.counters.best_score = score
            save_policy(self.agent, self.out / POLICY, self.meta())
        return agg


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


LOSS_COLUMNS = ("critic_loss", "q_mean", "actor_loss")


def _loss_columns(losses: dict[str, float]) -> dict[str, Any]:
    """The last update's losses, blank before learning starts (fixed CSV columns)."""
    return {key: losses.get(key, "") for key in LOSS_COLUMNS}


def _out_of_time(run: _Run, started: float, base_s: float) -> bool:
    run.counters.wall_s = base_s + time.monotonic() - started
    limit = run.spec.max_minutes
    return limit is not None and run.counters.wall_s >= 60.0 * limit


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
    run = _Run(method, spec, out, cfg)
    if state is not None:
        run.restore(state)
        run.resumed_changes = changes
    run.begin(resumed=state is not None)
    logs = RunLog(out, *(run.counters.episode if state is not None else None,) * 2)
    try:
        _loop(run, logs)
    except KeyboardInterrupt:
        logs.close()
        raise TrainingInterruptedError(_interrupted(run, out)) from None
    logs.close()
    run.checkpoint()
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


def _interrupted(run: _Run, out: Path) -> str:
    """Checkpoint an interrupted run if it moved since the last one; say how to go on."""
    if run.learner.step > run.checkpointed_step:
        run.checkpoint()
    return (
        f"interrupted at step {run.learner.step}; checkpoint {out / 'checkpoint.pt'} "
        f"(step {run.checkpointed_step}); go on with: "
        f"{_resume_command(run.method.name, out, run.spec.steps)}"
    )


def _loop(run: _Run, logs: RunLog) -> None:
    started, base_s = time.monotonic(), run.counters.wall_s
    progress = _Progress(run)
    try:
        while run.learner.step < run.spec.steps and not _out_of_time(run, started, base_s):
            before = run.learner.step
            for row, losses in run.advance():
                _out_of_time(run, started, base_s)
                row["wall_s"] = round(run.counters.wall_s, 1)
                logs.write(TRAIN_CSV, row | _loss_columns(losses), row["episode"])
                progress.episode(run.learner.step - before, row["return"])
                before = run.learner.step
                _after_episode(run, logs, progress, row["episode"])
            progress.moved(run.learner.step - before)
    finally:
        progress.close()
        _out_of_time(run, started, base_s)  # the wall time up to an interruption too


def _after_episode(run: _Run, logs: RunLog, progress: _Progress, episode: int) -> None:
    """Validation and the checkpoint due after episode ``episode``."""
    if episode % run.spec.eval_every == 0:
        agg = run.validate()
        logs.write(EVAL_CSV, {"episode": episode} | agg, episode)
        progress.validated(agg)
    if episode % run.spec.checkpoint_every == 0:
        run.checkpoint()


class _Progress:
    """The training bar: steps, the latest episode return, the last validation.

    Before the updates begin (random actions, or a resumed run refilling its buffer) the
    steps run many times faster than after: that warm-up has its own bar, closed when the
    updates begin, so the training bar's rate and ETA are those of updating steps. Text is
    formatted once per episode, never per step.
    """

    def __init__(self, run: _Run) -> None:
        self.run, self.validation = run, "none yet"
        self.warming = not self._updating()
        self.bar = self._bar()

    def _updating(self) -> bool:
        learner = self.run.learner
        return learner.step >= max(self.run.td3.learning_starts, learner.refill_until)

    def _bar(self) -> Any:
        from tqdm import tqdm

        desc = "warm-up (no updates)" if self.warming else "training"
        run = self.run
        return tqdm(total=run.spec.steps, initial=run.learner.step, mininterval=30,
                    unit="step", desc=desc, leave=not self.warming)  # fmt: skip

    def moved(self, steps: int) -> None:
        """``steps`` more env steps (the bar restarts when the updates begin)."""
        if not steps:
            return
        self.bar.update(steps)
        if self.warming and self._updating():
            self.bar.close()
            self.warming = False
            self.bar = self._bar()

    def episode(self, steps: int, ret: float) -> None:
        """An episode of ``steps`` steps ended with return ``ret``."""
        self.moved(steps)
        self.bar.set_postfix_str(f"return {ret:.1f}, validation {self.validation}", refresh=False)

    def validated(self, agg: dict[str, float]) -> None:
        """A validation ended with aggregate ``agg``."""
        self.validation = f"{agg['completion_rate']:.0%} completed"

    def close(self) -> None:
        self.bar.close()
