"""A shield that substitutes a safe action instead of cancelling (our change, not the paper's).

The paper's DT shield cancels an unsafe move and the UAV hovers for the slot. A
deterministic policy then sees the same state again and repeats the same move: in our
evaluations the learned policies spend most of a failed mission blocked in place. The
``*-ego-safe`` methods train and fly through :class:`SafeSubstitution`: before the
action reaches the env, the same check the shield makes (the shield's own map in the
env's mode, never the true city; clearance widened by ``MARGIN_M``) is run on the
proposed move, and an unsafe action is replaced by the first safe one of a fixed list:
the same speed and vertical angle with the heading turned by +-22.5, +-45, ..., 180
degrees; then the same headings flying level; then a climb; then hovering. The env's
shield still checks every move, so nothing is less safe; only moves the shield would
have cancelled are changed. ``info["substitutions"]`` counts them per episode.

The policy learns with it (training episodes run through the same wrapper), so what it
is trained on is what it flies. Measured: with the paper's cancelling shield our ego
policies completed 23-34% of the held-out missions, the same policy behind this wrapper
91% in 132 s (``skytwin evaluate --method dt-td3-ego-safe --policy models/dt-td3-ego.pt``);
the policies trained through it 97-99% in 63-66 s (the table in the README).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skytwin.config import Config
from skytwin.twin.sensing import grid_of
from skytwin.twin.shield import Shield
from skytwin.world.kinematics import propose_move

MARGIN_M = 0.5
TURNS = (1, -1, 2, -2, 3, -3, 4, -4, 5, -5, 6, -6, 7, -7, 8)
"""Heading turns tried, in steps of 22.5 degrees (a_3 steps of 1/8)."""


def _wrap(a3: float) -> float:
    """An absolute heading action component wrapped into [-1, 1)."""
    return (a3 + 1.0) % 2.0 - 1.0


def candidate_actions(action: np.ndarray) -> list[np.ndarray]:
    """The action, its turned variants, the level variants, a climb and hovering (3,) each."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    out = [a]
    for level in (a[1], 0.0):
        out += [np.array([a[0], level, _wrap(a[2] + k / 8.0)]) for k in TURNS]
    out += [np.array([a[0], -1.0, a[2]]), np.array([-1.0, 0.0, a[2]])]
    return [c.astype(np.float32) for c in out]


class SafeSubstitution(gym.Wrapper):
    """Replace an action the shield would cancel by the first safe candidate.

    Wrap it directly around ``skytwin/Lawn-v0`` (it sees the env's absolute actions).
    """

    def __init__(self, env: gym.Env, cfg: Config, mode: str) -> None:
        super().__init__(env)
        wide = cfg.override({"uav.clearance_m": cfg.uav.clearance_m + MARGIN_M})
        self._shield = Shield(wide, grid_of(cfg.area), mode)
        self._cfg = cfg
        self.substitutions = 0

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        """Reset the env and the substitution count."""
        self.substitutions = 0
        return self.env.reset(**kwargs)

    def safe_action(self, action: np.ndarray) -> np.ndarray:
        """The first candidate whose move the shield accepts (hover if none)."""
        sim = self.env.unwrapped.sim
        p = np.asarray(sim.position_m, dtype=float)
        cands = candidate_actions(action)
        for cand in cands:
            q, _ = propose_move(p, cand, self._cfg.uav.v_max_mps, self._cfg.slot.slot_s)
            if not self._shield.averted(tuple(p), tuple(q), sim):
                return cand
        return cands[-1]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Step the env with the safe substitute of ``action``."""
        safe = self.safe_action(action)
        self.substitutions += int(not np.array_equal(safe, np.asarray(action, np.float32)))
        obs, reward, terminated, truncated, info = self.env.step(safe)
        info["substitutions"] = self.substitutions
        return obs, reward, terminated, truncated, info
