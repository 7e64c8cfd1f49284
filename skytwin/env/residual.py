"""Residual actions on a rule: the policy corrects a classical rule (ours, not the paper's).

Residual reinforcement learning (Johannink et al., ICRA 2019; Silver et al., 2018) learns
a correction added to a fixed controller's action instead of the whole action. A learner
taught by a rule and then trained on its own keeps most of the rule's speed but not all
of it (the ``*-ego-seen`` runs: 5-8 s a mission slower than the safe glide that taught
them, results/REPORT.md); a residual policy that outputs 0 flies the rule exactly, so
training starts from the rule's missions and can only learn where to leave them.

:class:`ResidualRule` wraps an env whose actions the rule speaks (the ego envs' target
frame, :mod:`skytwin.env.ego_state`):

- the env's action is ``clip(rule(s) + scale * a, -1, 1)`` for the policy's ``a`` in
  [-1, 1]^A (``scale`` = :data:`RESIDUAL_SCALE`);
- the observation is the inner one with the rule's action at ``s`` appended (A entries
  in [-1, 1]), so the policy sees what it corrects.

A correction can hold the UAV where the rule alone would move on (measured: hovering 3 m
under the ceiling, where the safe glide asks for a short straight climb, for the rest of
the episode, at times serving a GU through a building at a trickle). After
:data:`STALL_SLOTS` slots in a row in which the UAV did not move although the rule asked
it to (the rule's own hover, over a GU it serves, is not a stall), the rule flies alone
until the UAV moves again; ``info`` counts those slots (``rule_fallbacks``).

The rule is passed in (a :class:`skytwin.policy.Policy`: ``reset(env)``, ``act(obs, env)``
reading the simulator through ``env.unwrapped``), so this layer imports no planner.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

RESIDUAL_SCALE = 0.5
"""The policy's authority: its action, times this, is added to the rule's. At 0.5 the
heading can turn by up to 90 degrees either way and the speed change by a quarter of
v_max: room to cut a corner or come lower, not to fly a different mission."""


STALL_SLOTS = 5
"""Slots in a row held still against the rule after which the rule flies alone."""

MOVED_M = 0.5
"""A slot whose start and end are closer than this did not move [m]."""


class ResidualRule(gym.Wrapper):
    """The env's action is the rule's plus ``scale`` times the policy's (module doc).

    Args:
        env: an env with a Box action space in [-1, 1]^A, in the frame the rule acts in.
        rule: the policy whose action is corrected.
        scale: the policy's authority (:data:`RESIDUAL_SCALE`).
    """

    def __init__(self, env: gym.Env, rule: Any, scale: float = RESIDUAL_SCALE) -> None:
        super().__init__(env)
        act, obs = env.action_space, env.observation_space
        if not (np.all(act.low == -1.0) and np.all(act.high == 1.0)):
            raise ValueError(f"ResidualRule needs actions in [-1, 1]; the env's are {act}")
        if not 0.0 < scale <= 2.0:
            raise ValueError(f"residual scale {scale!r}; allowed: 0 < scale <= 2")
        self.rule, self.scale = rule, float(scale)
        n = act.shape[0]
        low = np.concatenate([obs.low, -np.ones(n)]).astype(np.float32)
        high = np.concatenate([obs.high, np.ones(n)]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._base = np.zeros(n)
        self._still, self._fallbacks = 0, 0

    def _with_base(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` with the rule's action at the current state appended (and kept)."""
        self._base = np.clip(np.asarray(self.rule.act(obs, self), dtype=float), -1.0, 1.0)
        return np.concatenate([np.asarray(obs, dtype=np.float32), self._base.astype(np.float32)])

    def env_action(self, action: np.ndarray) -> np.ndarray:
        """The action the inner env flies for the policy's ``action``."""
        return np.clip(self._base + self.scale * np.asarray(action, dtype=float), -1.0, 1.0)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        """Reset the env and the rule; the observation with the rule's first action."""
        obs, info = self.env.reset(**kwargs)
        self.rule.reset(self)
        self._still, self._fallbacks = 0, 0
        return self._with_base(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Fly the rule's action corrected by ``action`` (the rule alone after a stall)."""
        sim = self.env.unwrapped.sim
        start_m = np.array(sim.position_m, dtype=float)
        rule_moves = self._base[0] > -1.0  # the speed component: -1 is a hover
        stalled = self._still >= STALL_SLOTS
        self._fallbacks += stalled
        flown = self._base.copy() if stalled else self.env_action(action)
        obs, reward, terminated, truncated, info = self.env.step(flown)
        moved = np.linalg.norm(np.asarray(sim.position_m) - start_m) > MOVED_M
        self._still = self._still + 1 if rule_moves and not moved else 0
        info = info | {"rule_fallbacks": self._fallbacks}
        return self._with_base(obs), reward, terminated, truncated, info
