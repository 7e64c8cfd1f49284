"""One episode of a policy on a scene: the rollout every command and figure shares.

:func:`fly` is what evaluation (``skytwin.evaluate``), the mission command
(``skytwin.jobs.mission``), training's validation and the figures run for a mission: reset
on the scene, one action per slot until the episode ends, the final metrics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from skytwin.env.lawn import METRIC_NAMES as METRIC_KEYS
from skytwin.twin.occupancy import OccupancyTwin

EXTRA_COUNTS = (
    "substitutions", "substitutions_boundary", "substitutions_obstacle", "clamps",
    "rule_fallbacks",
)  # fmt: skip
"""Per-mission counts some envs report in ``info``, kept in a mission's metrics
(``rule_fallbacks``: :mod:`skytwin.env.residual`)."""
SENSING_KEYS = OccupancyTwin.metric_keys
"""Per-mission numbers of noisy sensing (``OccupancyTwin.metrics``), kept when present."""


def fly(env: Any, policy: Any, scene: Any, seed: int | None = None, on_step=None) -> dict:
    """Fly one deterministic episode of ``policy`` on ``scene``; the final metrics.

    Args:
        env: a ``skytwin/Lawn-v0`` env.
        policy: a :class:`skytwin.policy.Policy`.
        scene: the city and GUs to fly.
        seed: the episode seed (fading draws).
        on_step: optional callback ``on_step(env)`` after reset and after every slot.

    Returns:
        The final ``info``'s episode metrics (``METRIC_KEYS``) as plain Python values.
    """
    obs, info = env.reset(seed=seed, options={"scene": scene})
    policy.reset(env)
    if on_step:
        on_step(env)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, env))
        done = terminated or truncated
        if on_step:
            on_step(env)
    return fly_metrics(info)


def fly_metrics(info: dict) -> dict:
    """A finished episode's metrics from its last ``info`` (``METRIC_KEYS``, counts)."""
    metrics = {key: _plain(info.get(key)) for key in METRIC_KEYS}
    for key in EXTRA_COUNTS:  # substitutions (skytwin.env.substitute), clamps (uav.boundary)
        if key in info:
            metrics[key] = int(info[key])
    for key in SENSING_KEYS:
        if key in info:
            metrics[key] = _plain(info[key])
    return metrics


def _plain(value: Any) -> Any:
    """Convert numpy scalars to Python and nan to None (JSON-friendly)."""
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
