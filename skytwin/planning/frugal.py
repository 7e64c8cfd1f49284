"""The least-energy reference (``planner-oracle-energy``): the clairvoyant portfolio, by joules.

What: the same clairvoyance as ``planner-oracle`` (:mod:`skytwin.planning.portfolio`:
every candidate flown to the end on a copy of the episode before the first slot, the
chosen flight replayed exactly), with the energy spent (``skytwin.energy``) as the
objective in place of the slots, and a portfolio that adds slower flights: every rule
candidate (serving on the move, the fixed actions and the glides, with and without the
whole city in the twin) flown again with its speed capped at the speed of least energy
per metre (maximum range, ~18 m/s with Zeng's parameters) and at the speed of least
power (maximum endurance, ~10 m/s, the cheapest way to be in the air, so the cheapest
way to serve on the move where the rate allows). The time portfolio stays in it, so
the least-energy flight is never dearer than the least-time one's energy.

Why: "fly at full speed, hover to serve" is neither the most frugal way to fly (707 W
at 40 m/s, 17.7 J/m against 8.8 J/m at 18 m/s) nor to serve (hover 168.5 W against
126 W at 10 m/s); a planner asking "how much battery" needs the least-energy flight
beside the least-time one.

Left out: the own plan and the learned and replanning candidates are not slowed (their
plans and policies assume the full speed); a per-leg speed (fast to the GU, slow while
serving) is not searched: a candidate flies one cap throughout.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.energy import min_energy_speed_mps, min_power_speed_mps
from skytwin.planning.portfolio import Candidate
from skytwin.policy import Policy

SLOWED = ("on-the-move", "scripted-")
"""Label prefixes of the candidates flown again slower: the rules (not the own plan, the
replanners or the learned policies)."""


class SpeedCapped:
    """A policy whose commanded speed is capped at ``fraction`` of v_max.

    The action's first component is the speed (``(a0 + 1) / 2 x v_max`` in every env of
    the project; the frames and the substituting shield change the heading only).
    """

    def __init__(self, policy: Policy, fraction: float) -> None:
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fraction = {fraction!r} must lie in (0, 1]")
        self.policy, self.fraction = policy, fraction
        self.name = f"{getattr(policy, 'name', 'policy')}@{fraction:.2f}"

    def reset(self, env: Any) -> None:
        """Reset the wrapped policy."""
        self.policy.reset(env)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """The wrapped policy's action with its speed component capped."""
        action = np.array(self.policy.act(obs, env), copy=True)
        action[0] = min(float(action[0]), 2.0 * self.fraction - 1.0)
        return action


def cap_speeds(cfg: Config) -> dict[str, float]:
    """Label -> the speed cap as a fraction of v_max: the range and the endurance speeds."""
    v_max = cfg.uav.v_max_mps
    speeds = {
        "range": min_energy_speed_mps(cfg.energy),
        "endurance": min_power_speed_mps(cfg.energy),
    }
    return {label: min(1.0, v / v_max) for label, v in speeds.items()}


def energy_portfolio(candidates: list[Candidate], cfg: Config) -> list[Candidate]:
    """``candidates`` and each rule candidate again at the range and endurance speeds."""
    out = list(candidates)
    for label, fraction in cap_speeds(cfg).items():
        if fraction >= 1.0:
            continue
        for cand in candidates:
            if cand.label.startswith(SLOWED):
                out.append(_slowed(cand, label, fraction))
    return out


def _slowed(cand: Candidate, label: str, fraction: float) -> Candidate:
    make = cand.make_policy
    return dataclasses.replace(
        cand, label=f"{cand.label}@{label}", make_policy=lambda: SpeedCapped(make(), fraction)
    )
