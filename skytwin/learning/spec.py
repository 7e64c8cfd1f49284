"""How a method's training run is sized (:class:`RunSpec`) and its agent's settings.

What: the run's length, cap, update rate, mini-batch and number of envs, each recorded
in ``policy.json``; :func:`td3_config` turns them and the method into the agent's
hyper-parameters. Why apart: the run (``method_run``), its resume checks (``resume``) and
the seed runs (``seed_runs``) all read the spec, and none of them should need the others.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from skytwin.config import Config
from skytwin.methods import Method

VECTOR_BATCH = 1024
"""The mini-batch of a run with ``envs`` > 1: ``mlp`` updates there ran at 70 % of the
machine's matmul rate, at 61 % at batch 256 (results/benchmarks/td3_update_batches.json)."""


VECTOR_UTD = 0.25
"""Updates per env step of a run with ``envs`` > 1: ``VECTOR_BATCH x VECTOR_UTD`` = 256
sampled transitions per env step, as one env at batch 256 and one update a step."""


@dataclass(frozen=True)
class RunSpec:
    """How long and how to train (every field is recorded in ``policy.json``)."""

    steps: int = 100_000
    seed: int = 0
    preset: str = "compact"
    train_freq: int = 1
    buffer_size: int | None = None
    learning_starts: int | None = None
    batch_size: int | None = None
    max_minutes: float | None = None
    eval_every: int = 20
    checkpoint_every: int = 10
    threads: int = 1
    compile_networks: bool = False
    envs: int = 1
    utd: float | None = None
    eval_every_minutes: float | None = None
    """Validate by wall time instead of every ``eval_every`` episodes (None: by episodes)."""

    def __post_init__(self) -> None:
        """Refuse a cap of 0 minutes, envs or batch < 1, utd <= 0 or utd with a train_freq.

        A wall-time cap of 0 would ship an untrained policy; utd and train_freq both set
        the update rate.
        """
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(
                f"--max-minutes {self.max_minutes:g}: the wall-time cap must be > 0 minutes; "
                "leave it out for none"
            )
        if self.eval_every_minutes is not None and not (
            math.isfinite(self.eval_every_minutes) and self.eval_every_minutes > 0
        ):
            raise ValueError(
                f"--eval-every-minutes {self.eval_every_minutes!r}: the time between "
                "validations must be a finite number of minutes > 0; leave it out to "
                "validate every --eval-every episodes"
            )
        if not (isinstance(self.envs, int) and self.envs >= 1):
            raise ValueError(f"--envs {self.envs!r}: the number of envs must be an integer >= 1")
        if self.batch_size is not None and not self.batch_size >= 1:
            raise ValueError(f"--batch-size {self.batch_size!r}: the mini-batch must be >= 1")
        if self.utd is not None and not (math.isfinite(self.utd) and self.utd > 0):
            raise ValueError(
                f"--utd {self.utd!r}: updates per env step must be a finite number > 0"
            )
        if self.utd is not None and self.train_freq != 1:
            raise ValueError(
                f"--utd {self.utd:g} and --train-freq {self.train_freq}: both set the update"
                f" rate; give one (--utd {1 / self.train_freq:g} is --train-freq {self.train_freq})"
            )

    @property
    def rate(self) -> float | None:
        """The updates per env step the run takes (None: ``1 / train_freq``)."""
        if self.utd is None and self.envs > 1 and self.train_freq == 1:
            return VECTOR_UTD
        return self.utd

    def record(self) -> dict[str, Any]:
        """The spec as ``policy.json`` records it.

        ``envs`` and ``utd`` only when not one env's, ``eval_every_minutes`` only when set:
        the records made before them stay as they were.
        """
        spec = dataclasses.asdict(self)
        if self.envs == 1 and self.utd is None:
            del spec["envs"], spec["utd"]
        if self.eval_every_minutes is None:
            del spec["eval_every_minutes"]
        return spec


TEACHER_BC_ALPHA = 2.5
"""TD3+BC's alpha for a run with a teacher (the value of Fujimoto and Gu, 2021): without
it, plain TD3 updates after the cloning lose the clone (results/REPORT.md, issue 21)."""


def td3_config(method: Method, spec: RunSpec, cfg: Config) -> Any:
    """The agent's hyper-parameters: the paper's, DDPG's variant, the run's sizes."""
    from skytwin.agents.td3 import ddpg_config

    td3 = cfg.td3
    changes = {"buffer_size": spec.buffer_size or td3.buffer_size}
    if spec.learning_starts is not None:
        changes["learning_starts"] = spec.learning_starts
    if spec.batch_size is not None or spec.envs > 1:
        changes["batch_size"] = spec.batch_size or VECTOR_BATCH
    if method.taught and td3.bc_alpha == 0:
        changes["bc_alpha"] = TEACHER_BC_ALPHA
    td3 = dataclasses.replace(td3, **changes)
    return ddpg_config(td3) if method.algo == "ddpg" else td3
