"""The reward r^t (docs/design.md section 3, the paper's section IV-B), as named terms.

r^t = g(r_s) (+ r7 on the completing slot), g(x) = 2 / (1 + e^-x) - 1 = tanh(x / 2),
r_s = r1 + r2 + r3 + r4 + r5 + r6:

- r1 = -w1 when the move was averted by the shield or crashed into a true building.
- r2 = -w2 when the commanded speed v < J_vr * v_max.
- r3 = -w3 * t (t the 1-based slot index).
- r4 = w4 * R_uk + b4 when a GU receives data this slot (R_uk in Mbit/s), else 0.
- r5 on Delta d = d^{t-1} - d^t, the 3-D distance to this slot's target GU (positive
  when closer): w51 |Dd| if Dd > J_dr; w52 |Dd| if -J_dr <= Dd <= J_dr; -w51 |Dd| if
  Dd < -J_dr. 0 when there is no target.
- r6 = w6 * DS if DS > 0 else -w6, DS the cells covered by the communication footprint
  for the first time this episode.
- r7 = w7 - t_f on the slot t_f that serves the last GU, else 0.

Every function here is pure: it reads a slot outcome (anything with the attributes of
``skytwin.simulator.SlotOutcome``) and the config, nothing else.
"""

from __future__ import annotations

import math
from typing import Any

from skytwin.config import Config, RewardConfig

TERM_NAMES = ("r1", "r2", "r3", "r4", "r5", "r6", "r7", "shaped", "total")


def shaped(x: float) -> float:
    """g(x) = 2 / (1 + exp(-x)) - 1, computed as tanh(x / 2): no overflow for any x."""
    return math.tanh(0.5 * float(x))


def distance_term(delta_m: float, rc: RewardConfig) -> float:
    """r5 for a distance change ``delta_m`` = d^{t-1} - d^t [m] (nan -> 0: no target)."""
    if not math.isfinite(delta_m):
        return 0.0
    if delta_m > rc.j_dr_m:
        return rc.w51 * abs(delta_m)
    if delta_m >= -rc.j_dr_m:
        return rc.w52 * abs(delta_m)
    return -rc.w51 * abs(delta_m)


def exploration_term(new_cells: int, rc: RewardConfig) -> float:
    """r6 for ``new_cells`` cells covered by the communication footprint for the first time."""
    return rc.w6 * new_cells if new_cells > 0 else -rc.w6


def service_term(served_user: int, rate_uk_bps: float, rc: RewardConfig) -> float:
    """r4 = w4 * R_uk [Mbit/s] + b4 when GU ``served_user`` (>= 0) got data, else 0."""
    return rc.w4 * rate_uk_bps / 1e6 + rc.b4 if served_user >= 0 else 0.0


def reward_terms(outcome: Any, cfg: Config) -> dict[str, float]:
    """Every term of r^t by name: r1..r7, "shaped" = g(r1 + ... + r6), "total" = r^t.

    Args:
        outcome: the slot's ``SlotOutcome`` (t, speed_mps, averted, crash,
            target_dist_before_m, target_dist_after_m, served_user, rate_uk_bps,
            covered_cells, done).
        cfg: the configuration (reward weights, v_max).
    """
    rc = cfg.reward
    delta_m = float(outcome.target_dist_before_m) - float(outcome.target_dist_after_m)
    terms = {
        "r1": -rc.w1 if (outcome.averted or outcome.crash) else 0.0,
        "r2": -rc.w2 if outcome.speed_mps < rc.j_vr * cfg.uav.v_max_mps else 0.0,
        "r3": -rc.w3 * outcome.t,
        "r4": service_term(int(outcome.served_user), float(outcome.rate_uk_bps), rc),
        "r5": distance_term(delta_m, rc),
        "r6": exploration_term(int(outcome.covered_cells), rc),
        "r7": rc.w7 - outcome.t if (outcome.done and outcome.completed_user >= 0) else 0.0,
    }
    terms["shaped"] = shaped(sum(terms[f"r{i}"] for i in range(1, 7)))
    terms["total"] = terms["shaped"] + terms["r7"]
    return {name: float(value) for name, value in terms.items()}
