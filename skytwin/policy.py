"""The one interface every way of flying implements (learned, scripted, planner).

``reset(env)`` right after ``env.reset()``, then ``act(obs, env)`` once per slot; the
env is passed so a policy may read what its state allows (a planner reads the
simulator behind the env; a learned or scripted policy only ``obs``).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class Policy(Protocol):
    """What flies a mission: reset once per episode, then one action per slot."""

    def reset(self, env: Any) -> None:
        """Prepare for the episode ``env`` has just been reset to."""

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """(A,) float32 action in [-1, 1] for observation ``obs`` of ``env``."""
