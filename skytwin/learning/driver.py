"""The one training driver: episodes to a step budget or a time cap, validation, checkpoints.

What: :class:`TrainingRun` is a run's live state (its env or vector env, the agent, the
:class:`~skytwin.learning.learner.Learner` that flies and learns, the counters) and the
one checkpoint format; :func:`drive` runs it. Two kinds of run are built on it:
``skytwin.learning.method_run`` (a method of the registry, ``skytwin train``: validation
cities, the best policy kept, the record) and ``skytwin.learning.loop`` (any Gymnasium
env: the Pendulum benchmark, the tests). Why one: a fix to resume, the time cap, the
schedule or the logs holds for every training.

The schedule (:class:`Schedule`): validation after the advance (one episode of one env,
one vector step or rollout of many) in which the episode count reaches a multiple of
``eval_every_episodes``, the step count one of ``eval_every_steps`` or the wall time
one of ``eval_every_minutes`` (0 turns each off), and at the end if asked; a checkpoint
after the advance in which the episode count reaches a multiple of ``checkpoint_every``;
each at most once an advance. A run ends
at ``steps`` (its last episode cut there; a vector run at the first advance at or past
it) or, earlier, once ``max_minutes`` of wall time are spent over the whole run,
resumed parts included.

The checkpoint (``checkpoint.pt``, written atomically): ``identity`` (what a resumed run
must share with the run it continues), ``envs`` (how many envs it steps), the learner's
state (agent, rng states, the env streams and, when the run stores it, the replay
buffer) and ``counters`` (step, episode, wall time, the best validation score and every
validation's ``(step, *score)``). A NaN or inf loss stops the run with
:class:`~skytwin.learning.learner.TrainingDivergedError`; no checkpoint is written after
it, so the last good one is kept.

Logs (``skytwin.agents.logbook``): a ``train.csv`` row per episode (its info, the wall
time and the last update's losses), an ``eval.csv`` row per validation, TensorBoard at
the episode count.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skytwin.agents.checkpoint import CheckpointError, save_checkpoint
from skytwin.agents.logbook import CHECKPOINT, EVAL_CSV, TRAIN_CSV, RunLog, episode_row
from skytwin.learning.learner import Episode, Learner, TrainingDivergedError

LOSS_COLUMNS = ("critic_loss", "q_mean", "actor_loss")
"""The off-policy learner's losses, as ``train.csv`` columns."""


@dataclass(frozen=True)
class Schedule:
    """When a run stops, validates and checkpoints (see the module docstring)."""

    steps: int
    """Env steps to train for."""
    checkpoint_every: int
    """Checkpoint after every this many episodes."""
    eval_every_episodes: int = 0
    """Validate after every this many episodes (0: not by episodes)."""
    eval_every_steps: int = 0
    """Validate after the episode that reaches a multiple of this many steps (0: not by steps)."""
    eval_every_minutes: float = 0.0
    """Validate after the advance that reaches a multiple of this much wall time (0: not by
    time): the same validations per minute for runs whose steps cost differently."""
    max_minutes: float | None = None
    """Stop after this much wall time over the whole run (None: no cap)."""
    progress: bool = True
    """Show the progress bar."""
    validate_at_end: bool = False
    """Validate once more where the run ends, unless it just did."""


@dataclass
class Counters:
    """What a run has done so far, saved in its checkpoint."""

    episode: int = 0
    wall_s: float = 0.0
    best_score: tuple = (-math.inf, -math.inf)
    evaluations: list[tuple] = field(default_factory=list)


class TrainingRun:
    """The live state of one training run and its checkpoint; :func:`drive` runs it.

    A kind of run says what it trains on by the hooks below: :meth:`validate` (required),
    :meth:`first_seed` and :meth:`episode_options` (the training resets),
    :meth:`stores_buffer`, :meth:`on_best`, :meth:`on_checkpoint` and
    :meth:`validation_text`.
    """

    def __init__(
        self,
        env: Any,
        agent: Any,
        learner: Learner,
        schedule: Schedule,
        out: Path,
        identity: dict[str, Any],
    ) -> None:
        self.env, self.agent, self.learner = env, agent, learner
        self.schedule, self.out, self.identity = schedule, Path(out), identity
        self.counters = Counters()
        self.resumed = False
        self.checkpointed_step = 0
        self.checkpointed_episode = 0
        self.vector = learner.n_envs is not None

    # -- hooks -----------------------------------------------------------------------
    def validate(self) -> tuple[dict[str, Any], tuple]:
        """A validation: its ``eval.csv`` row (without the episode) and its score."""
        raise NotImplementedError

    def first_seed(self) -> int | None:
        """The seed of a fresh run's first training reset (None: the env's stream)."""
        return None

    def episode_options(self) -> dict[str, Any] | None:
        """The reset options of the next training episode (one env)."""
        return None

    def vector_options(self) -> dict[str, Any] | None:
        """The reset options of the vector env (its autoresets use them too)."""
        return None

    def stores_buffer(self) -> bool:
        """Whether the checkpoint holds the replay buffer (needed for an exact resume)."""
        return True

    def on_best(self) -> None:
        """A validation scored at least as well as every one before."""

    def on_checkpoint(self) -> None:
        """A checkpoint was just written."""

    @property
    def loss_columns(self) -> tuple[str, ...]:
        """The last update's losses in each ``train.csv`` row (blank before the first)."""
        return LOSS_COLUMNS

    @property
    def warmup_steps(self) -> int:
        """The steps before the first update (the progress bar times only those after)."""
        return self.agent.cfg.learning_starts

    def validation_text(self, row: dict[str, Any]) -> str:
        """The progress bar's words for a validation."""
        return f"return {row['return_mean']:.1f}"

    # -- checkpoints -----------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        """The run's ``checkpoint.pt``."""
        return self.out / CHECKPOINT

    def state(self) -> dict[str, Any]:
        """The whole run state for ``checkpoint.pt``."""
        return {
            "identity": self.identity,
            "envs": self.learner.n_envs or 1,
            **self.learner.state(with_buffer=self.stores_buffer()),
            "counters": {"step": self.learner.step, **dataclasses.asdict(self.counters)},
        }

    def restore(self, state: dict[str, Any]) -> bool:
        """Continue from a :meth:`state`; True if it held the replay buffer.

        Raises:
            CheckpointError: the checkpoint does not fit this agent or env.
        """
        c = state["counters"]
        try:
            had_buffer = self.learner.restore(state, c["step"])
        except (KeyError, RuntimeError, ValueError) as err:
            problem = f"does not fit this agent/env: {err}"
            raise CheckpointError(self.checkpoint_path, problem) from err
        self.counters = Counters(
            c["episode"],
            float(c.get("wall_s", 0.0)),
            tuple(c.get("best_score", (-math.inf, -math.inf))),
            [tuple(e) for e in c.get("evaluations", [])],
        )
        self.resumed = True
        self.checkpointed_step, self.checkpointed_episode = self.learner.step, c["episode"]
        return had_buffer

    def checkpoint(self) -> None:
        """Write ``checkpoint.pt`` atomically (at an episode boundary)."""
        save_checkpoint(self.checkpoint_path, self.state())
        self.checkpointed_step, self.checkpointed_episode = self.learner.step, self.counters.episode
        self.on_checkpoint()

    def diverged(self, err: Exception) -> TrainingDivergedError:
        """The error for a non-finite loss, saying which checkpoint is kept."""
        kept = (
            f"the last good checkpoint {str(self.checkpoint_path)!r} (episode "
            f"{self.checkpointed_episode}) is kept"
            if self.checkpoint_path.is_file()
            else "no checkpoint had been written yet"
        )
        step = self.learner.step
        return TrainingDivergedError(f"training stopped at env step {step}: {err}; {kept}")

    # -- flying ----------------------------------------------------------------------
    def begin(self) -> None:
        """Start the N missions of a vector run (seeded on a fresh run); nothing for one env."""
        if self.vector:
            seed = None if self.resumed else self.first_seed()
            self.learner.start(seed=seed, options=self.vector_options())

    def advance(self) -> list[tuple[dict[str, Any], dict[str, float]]]:
        """The episodes that end next, as (CSV row, last losses).

        One env: its next episode; a vector env: those that its next step ends.
        """
        from skytwin.agents.td3 import NonFiniteLossError

        try:
            if self.vector:
                episodes = self.learner.vector_step()
            else:
                fresh = not self.resumed and self.counters.episode == 0
                episodes = [
                    self.learner.episode(
                        seed=self.first_seed() if fresh else None,
                        options=self.episode_options(),
                        stop_at=self.schedule.steps,
                    )
                ]
        except NonFiniteLossError as err:
            raise self.diverged(err) from err
        return [self._row(ep) for ep in episodes]

    def _row(self, ep: Episode) -> tuple[dict[str, Any], dict[str, float]]:
        """An ended episode's CSV row (counted) and its last losses."""
        self.counters.episode += 1
        info = {k: v for k, v in ep.info.items() if k != "episode_metrics"}  # also top-level
        row = episode_row(
            self.counters.episode, self.learner.step, ep.ret, ep.length, self.agent.n_updates, info
        )
        return row, ep.losses


def drive(run: TrainingRun) -> None:
    """Run ``run`` to its step budget or time cap, logging, validating and checkpointing.

    After each advance (one episode of one env, or one vector step or rollout, which may
    end several episodes) its rows are written, then at most one validation and one
    checkpoint follow, when the advance crossed their count. At the end, the run's
    closing validation (``Schedule.validate_at_end``) and a checkpoint where it ended.
    An interruption propagates with the last checkpoint kept: the caller decides whether
    to write one.
    """
    resumed = run.counters.episode if run.resumed else None
    logs = RunLog(run.out, resumed, None if resumed is None else resumed + 1)
    clock = _Clock(run)
    progress = Progress(run)
    try:
        run.begin()
        while run.learner.step < run.schedule.steps and not clock.out_of_time():
            before, first = run.learner.step, run.counters.episode
            before_s, moved = run.counters.wall_s, before
            for row, losses in run.advance():
                clock.out_of_time()
                row["wall_s"] = round(run.counters.wall_s, 1)
                losses = {key: losses.get(key, "") for key in run.loss_columns}
                logs.write(TRAIN_CSV, row | losses, row["episode"])
                progress.episode(run.learner.step - moved, row["return"])
                moved = run.learner.step
            progress.moved(run.learner.step - moved)
            clock.out_of_time()
            _after_advance(run, logs, progress, (first, before, before_s))
        if run.schedule.validate_at_end and not _validated_here(run):
            _validation(run, logs, progress, run.counters.episode)
    finally:
        progress.close()
        clock.out_of_time()  # the wall time up to an interruption too
        logs.close()
    if run.checkpointed_step != run.learner.step or not run.checkpoint_path.exists():
        run.checkpoint()  # resumable where it ended


def _crossed(every: int, before: int, after: int) -> int | None:
    """The last multiple of ``every`` in (before, after], None if none (or every = 0)."""
    if every <= 0 or after // every <= before // every:
        return None
    return after // every * every


def _after_advance(
    run: TrainingRun, logs: RunLog, progress: Progress, start: tuple[int, int, float]
) -> None:
    """The validation and the checkpoint due after an advance (each at most once).

    The advance took the episode count, the step count and the wall time from
    ``start`` = (episodes, steps, seconds) to where they are now.
    """
    c, schedule, step = run.counters, run.schedule, run.learner.step
    first, before, before_s = start
    by_episode = _crossed(schedule.eval_every_episodes, first, c.episode)
    by_step = _crossed(schedule.eval_every_steps, before, step)
    if by_episode is not None or by_step is not None or _time_crossed(schedule, before_s, c):
        _validation(run, logs, progress, c.episode if by_episode is None else by_episode)
    if _crossed(schedule.checkpoint_every, first, c.episode) is not None:
        run.checkpoint()


def _time_crossed(schedule: Schedule, before_s: float, c: Counters) -> bool:
    """Whether the wall time passed a multiple of ``schedule.eval_every_minutes``."""
    every_s = 60.0 * schedule.eval_every_minutes
    return every_s > 0 and math.floor(c.wall_s / every_s) > math.floor(before_s / every_s)


def _validation(run: TrainingRun, logs: RunLog, progress: Progress, episode: int) -> None:
    """A validation, written to ``eval.csv`` as of episode ``episode``.

    The row also holds the env steps and wall time it came at (``wall_s`` counts the
    validations before it).
    """
    row = validate(run)
    at = {"episode": episode, "step": run.learner.step, "wall_s": round(run.counters.wall_s, 1)}
    logs.write(EVAL_CSV, at | row, episode)
    progress.validated(run.validation_text(row))


def _validated_here(run: TrainingRun) -> bool:
    evaluations = run.counters.evaluations
    return bool(evaluations) and evaluations[-1][0] == run.learner.step


def validate(run: TrainingRun) -> dict[str, Any]:
    """One validation of ``run``: counted, the best kept; its ``eval.csv`` row."""
    row, score = run.validate()
    run.counters.evaluations.append((run.learner.step, *score))
    if score >= run.counters.best_score:
        run.counters.best_score = score
        run.on_best()
    return row


class _Clock:
    """The run's wall time, counted over its resumed parts, against ``max_minutes``."""

    def __init__(self, run: TrainingRun) -> None:
        self.run, self.started, self.base_s = run, time.monotonic(), run.counters.wall_s

    def out_of_time(self) -> bool:
        run = self.run
        run.counters.wall_s = self.base_s + time.monotonic() - self.started
        limit = run.schedule.max_minutes
        return limit is not None and run.counters.wall_s >= 60.0 * limit


class Progress:
    """The training bar: steps, the latest episode return, the last validation.

    Before the updates begin (random actions, or a resumed run refilling its buffer) the
    steps run many times faster than after: that warm-up has its own bar, closed when the
    updates begin, so the training bar's rate and ETA are those of updating steps. Text is
    formatted once per episode, never per step.
    """

    def __init__(self, run: Any) -> None:
        self.run, self.validation = run, "none yet"
        self.warming = not self._updating()
        self.bar = self._bar()

    def _updating(self) -> bool:
        learner = self.run.learner
        return learner.step >= max(self.run.warmup_steps, learner.refill_until)

    def _bar(self) -> Any:
        from tqdm import tqdm

        desc = "warm-up (no updates)" if self.warming else "training"
        schedule = self.run.schedule
        return tqdm(total=schedule.steps, initial=self.run.learner.step, mininterval=30,
                    unit="step", desc=desc, leave=not self.warming,
                    disable=not schedule.progress)  # fmt: skip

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

    def validated(self, text: str) -> None:
        """A validation ended; ``text`` says how it went."""
        self.validation = text

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()
