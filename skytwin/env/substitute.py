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
91% in 132 s (``dt-td3-ego.pt`` flown as ``dt-td3-ego-safe``, before a policy file was
bound to the method it records: ``load_policy`` now refuses that); the policies trained
through it 97-99% in 63-66 s (the held-out table in docs/results.md).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skytwin.config import Config
from skytwin.twin.footprint import grid_of
from skytwin.twin.shield import Shield
from skytwin.world.kinematics import clamp_into_box, heading_rad, propose_move

MARGIN_M = 0.5
COUNT_KEYS = ("substitutions", "substitutions_boundary", "substitutions_obstacle")
"""Per-episode counts in ``info``: every substitution, and split by why the move was unsafe."""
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
        uav, area = cfg.uav, cfg.area
        self._clamp = uav.boundary == "clamp"
        self._box = (area.size_x_m, area.size_y_m, uav.z_min_m, uav.z_max_m)
        self.counts = dict.fromkeys(COUNT_KEYS, 0)

    @property
    def substitutions(self) -> int:
        """Actions replaced this episode."""
        return self.counts["substitutions"]

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        """Reset the env and the substitution counts."""
        self.counts = dict.fromkeys(COUNT_KEYS, 0)
        return self.env.reset(**kwargs)

    def end_point(self, p: tuple, action: np.ndarray) -> tuple:
        """Where the env would move the UAV from ``p`` for ``action`` (before its shield)."""
        q, _ = propose_move(np.asarray(p), action, self._cfg.uav.v_max_mps, self._cfg.slot.slot_s)
        q = tuple(q.tolist())
        return clamp_into_box(p, q, heading_rad(action), self._box)[0] if self._clamp else q

    def unsafe_reason(self, p: tuple, action: np.ndarray) -> str | None:
        """``"boundary"``, ``"obstacle"`` or None: why the shield would cancel the move."""
        q = self.end_point(p, action)
        if self._shield.leaves_area(q):
            return "boundary"
        if self._shield.hits_known(p, q, self.env.unwrapped.sim):
            return "obstacle"
        return None

    def safe_action(self, action: np.ndarray) -> np.ndarray:
        """The first candidate whose move the shield accepts (hover if none)."""
        p = tuple(float(v) for v in self.env.unwrapped.sim.position_m)
        cands = candidate_actions(action)
        for cand in cands:
            if self.unsafe_reason(p, cand) is None:
                return cand
        return cands[-1]

    def _count_spurious(self, p: tuple, action: np.ndarray) -> None:
        """A substitution for an obstacle the true city does not hold is a spurious veto."""
        sim = self.env.unwrapped.sim
        if not self._shield.hits_known(p, self.end_point(p, action), sim.truth_view):
            sim.spurious_vetoes_total += 1

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Step the env with the safe substitute of ``action``."""
        p = tuple(float(v) for v in self.env.unwrapped.sim.position_m)
        safe = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        reason = self.unsafe_reason(p, safe)  # the move is checked once when it is safe
        if reason is not None:
            if reason == "obstacle" and not self.env.unwrapped.sim.twin.exact:
                self._count_spurious(p, safe)  # reported only for noisy sensing
            safe = self.safe_action(action)
            self.counts["substitutions"] += 1
            self.counts[f"substitutions_{reason}"] += 1
        obs, reward, terminated, truncated, info = self.env.step(safe)
        info.update(self.counts)
        return obs, reward, terminated, truncated, info
