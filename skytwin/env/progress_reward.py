"""A reward that counts what the mission costs: our ``progress`` reward axis (not the paper's).

The paper's reward squashes r1 + ... + r6 through g(x) = tanh(x / 2): any slot that
closes more than a few metres on the target or serves a GU at any rate reads about +1,
so a critic cannot tell a 68 Mbit/s slot from a 17 Mbit/s one, nor a straight leg from
a detour. Where a GU's data takes many slots (the ``heavy`` suites) that difference is
the mission time. The ``progress`` reward is linear in what matters, per slot:

==============  ==========================================================================
term            value
==============  ==========================================================================
data            useful bits delivered this slot (capped at what the GU still needed) / the
                data one GU needs: the mission sums to K
approach        ``APPROACH_WEIGHT`` * (d^{t-1} - d^t) / (v_max * delta_s): the 3-D
                distance closed on the slot's target, per slot's full-speed flight
time            ``-TIME_COST`` every slot
blocked         ``-BLOCKED_COST`` for a move the shield cancelled
crash           ``-CRASH_COST`` for a crash into a true building
energy          ``-energy_cost_per_kj`` * the slot's energy [kJ] (0 but in ``progress-energy``)
==============  ==========================================================================

A mission's return is then about K + approach - TIME_COST * slots - penalties: a
shorter mission scores higher by TIME_COST a slot, and data that arrives sooner is
discounted less. The approach term is a difference of distances (it sums to the
distance closed over a leg), so it guides without rewarding detours. The env's own
reward terms and episode metrics (``info``) are unchanged, so every table still reads
the paper's return.

The weights are a point on the reward axis (:data:`WEIGHTS`). ``progress`` is the one
above. ``progress-time`` charges 0.2 a slot and 30 a crash: with heavy data the data
term sums to K whatever the rate, so a descent that saves one slot of a GU's service
was worth only 0.05 (TIME_COST) against the crash cost of 5 of a move into the unknown;
at 0.2 a slot the slots a faster policy saves are a visible part of the return, and the
crash cost is raised so that ending a mission early (``uav.on_crash = end`` stops the
time cost too) never pays: 30 exceeds 0.2 x the slots left to any mission that is
still within its time (docs/results.md, issue 21). ``progress-energy`` is
``progress-time`` with ``ENERGY_COST_PER_KJ`` charged per kJ of the slot's energy
(``skytwin.energy``, issue 37): a hovering slot (168.5 W x 1.2 s = 0.20 kJ) costs 0.04
more, a full-speed one (707 W: 0.85 kJ) 0.17, a slot at the range speed (18 m/s, about
160 W: 0.19 kJ) 0.04; beside the 0.2 a slot of time, flying flat out to save a slot
still pays, but not where a slower leg serves as soon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from skytwin.env.reward import shaped

TIME_COST = 0.05
APPROACH_WEIGHT = 0.1
BLOCKED_COST = 0.5
CRASH_COST = 5.0
ENERGY_COST_PER_KJ = 0.2
"""``progress-energy``'s charge per kJ of a slot's energy (module docstring)."""


@dataclass(frozen=True)
class Weights:
    """The weights of the progress reward (see the module docstring)."""

    time_cost: float = TIME_COST
    approach_weight: float = APPROACH_WEIGHT
    blocked_cost: float = BLOCKED_COST
    crash_cost: float = CRASH_COST
    energy_cost_per_kj: float = 0.0


WEIGHTS = {
    "progress": Weights(),
    "progress-time": Weights(time_cost=0.2, crash_cost=30.0),
    "progress-energy": Weights(
        time_cost=0.2, crash_cost=30.0, energy_cost_per_kj=ENERGY_COST_PER_KJ
    ),
}
"""The progress rewards of the reward axis, by name."""

APPROACH_FOR_R5 = "paper-approach"
"""The reward axis's one change of the paper's reward: its r5 replaced by the approach term."""

REWARDS = ("paper", *WEIGHTS, APPROACH_FOR_R5)
"""The reward axis of a method: the paper's squashed reward, a :class:`ProgressReward`, or
the paper's with r5 replaced by the approach term (:class:`ApproachForR5`)."""


def progress_reward(
    outcome: Any, useful_bit: float, need_bit: float, step_m: float, weights: Weights = Weights()
) -> float:
    """The progress reward of one slot (see the module docstring).

    Args:
        outcome: the slot's ``skytwin.simulator.SlotOutcome``.
        useful_bit: the bits of this slot the served GU still needed [bit].
        need_bit: the data one GU needs [bit].
        step_m: the distance of a full-speed slot v_max * delta_s [m].
        weights: the reward's weights (``progress`` by default).
    """
    approach = approach_term(outcome, step_m, weights.approach_weight)
    reward = useful_bit / need_bit + approach - weights.time_cost
    if weights.energy_cost_per_kj:
        reward -= weights.energy_cost_per_kj * float(outcome.energy_j) / 1e3
    if outcome.crash:
        reward -= weights.crash_cost
    elif outcome.averted:
        reward -= weights.blocked_cost
    return reward


def approach_term(outcome: Any, step_m: float, weight: float = APPROACH_WEIGHT) -> float:
    """``weight`` * the 3-D distance closed on the slot's target / ``step_m`` (0: no target)."""
    closed_m = float(outcome.target_dist_before_m) - float(outcome.target_dist_after_m)
    return weight * closed_m / step_m if math.isfinite(closed_m) else 0.0


def useful_bits(sim: Any, outcome: Any) -> float:
    """The bits of the slot that the served GU still needed (0 when nobody was served)."""
    k = int(outcome.served_user)
    if k < 0:
        return 0.0
    need = sim.cfg.mission.data_mbit * 1e6
    before = float(sim.delivered_bit[k]) - float(outcome.bits)
    return float(np.clip(need - before, 0.0, outcome.bits))


class ProgressReward(gym.Wrapper):
    """Replace a ``skytwin/Lawn-v0`` env's reward by :func:`progress_reward`.

    Any wrapper may sit between (the slot's outcome is read from the unwrapped env).

    Args:
        env: the env.
        name: the reward's name on the reward axis (a key of :data:`WEIGHTS`).
    """

    def __init__(self, env: gym.Env, name: str = "progress") -> None:
        super().__init__(env)
        if name not in WEIGHTS:
            raise ValueError(f"progress reward {name!r} is not one of {', '.join(WEIGHTS)}")
        self._weights = WEIGHTS[name]
        cfg = env.unwrapped.cfg
        self._need_bit = cfg.mission.data_mbit * 1e6
        self._step_m = cfg.uav.v_max_mps * cfg.slot.slot_s

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        """Step the env; the reward is the slot's progress reward."""
        obs, _, terminated, truncated, info = self.env.step(action)
        sim = self.env.unwrapped.sim
        outcome = self.env.unwrapped.last_outcome
        reward = progress_reward(
            outcome, useful_bits(sim, outcome), self._need_bit, self._step_m, self._weights
        )
        return obs, reward, terminated, truncated, info


def paper_with_approach(terms: dict, approach: float) -> float:
    """r^t with r5 replaced by ``approach``: g(r1 + r2 + r3 + r4 + approach + r6) + r7.

    Args:
        terms: the slot's ``info["reward_terms"]`` (r1..r7, see ``skytwin.env.reward``).
        approach: the progress reward's approach term of the slot.
    """
    rest = sum(terms[f"r{i}"] for i in (1, 2, 3, 4, 6))
    return shaped(rest + approach) + terms["r7"]


class ApproachForR5(gym.Wrapper):
    """The paper's reward with its distance term r5 replaced by the approach term (ours).

    r5 rewards any closing of more than J_dr = 20 m with w51 |delta d| (up to 144 for a
    full-speed slot), so inside g it saturates whatever else happened; the approach term
    (``APPROACH_WEIGHT`` * distance closed / full-speed slot distance, at most 0.1) leaves
    the other terms audible. Everything else of the paper's reward stays; ``info`` and
    the evaluations still read the paper's return.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        cfg = env.unwrapped.cfg
        self._step_m = cfg.uav.v_max_mps * cfg.slot.slot_s

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        """Step the env; the reward is :func:`paper_with_approach` of the slot."""
        obs, _, terminated, truncated, info = self.env.step(action)
        approach = approach_term(self.env.unwrapped.last_outcome, self._step_m)
        return obs, paper_with_approach(info["reward_terms"], approach), terminated, truncated, info


def reward_wrapper(env: gym.Env, name: str) -> gym.Env:
    """``env`` trained on reward ``name`` of the reward axis (:data:`REWARDS`)."""
    if name == "paper":
        return env
    if name == APPROACH_FOR_R5:
        return ApproachForR5(env)
    return ProgressReward(env, name)
