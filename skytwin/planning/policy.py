"""The planners as policies: ``reset(env)`` after ``env.reset()``, then ``act(obs, env)``.

These thin adapters read the simulator behind the env (``env.unwrapped.sim``); the
planning itself is numpy-only. ``planner-oracle`` reads the true city (``sim.scene``),
``planner-twin`` only the twin map. Both fly under the env's shield like any policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.planning.guard import Guard
from skytwin.planning.oracle import RouteFollower, plan_oracle
from skytwin.planning.twin import TwinReplanner
from skytwin.policy import Policy

PLANNERS = ("planner-oracle", "planner-twin")


def _sim(env: Any) -> Any:
    sim = getattr(getattr(env, "unwrapped", env), "sim", None)
    if sim is None:
        raise ValueError("the env has no simulator: call env.reset() before the policy's reset")
    return sim


class OraclePlanner:
    """Full-knowledge planner (``planner-oracle``); see :mod:`skytwin.planning.oracle`.

    Args:
        cfg: the configuration (the env's).
        **plan_kwargs: forwarded to :func:`plan_oracle`.
    """

    name = "planner-oracle"

    def __init__(self, cfg: Config, **plan_kwargs: Any) -> None:
        self.cfg = cfg
        self.plan_kwargs = plan_kwargs
        self.follower: RouteFollower | None = None

    def reset(self, env: Any) -> None:
        """Plan the whole mission on the true city of the env's episode."""
        sim = _sim(env)
        route = plan_oracle(sim.cfg, sim.scene, **self.plan_kwargs)
        self.follower = RouteFollower(route, sim.cfg.uav.v_max_mps * sim.cfg.slot.slot_s)
        self.guard = Guard(sim.cfg, sim.shield_mode)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """Follow the route, shortened by the guard in the env's shield view."""
        sim = _sim(env)
        if self.follower is None:
            raise ValueError("call reset(env) before act()")
        return self.guard.action(sim, self.follower.target_point(sim.position_m, sim.served))


class TwinPlanner:
    """Twin-map replanner (``planner-twin``); see :mod:`skytwin.planning.twin`.

    Args:
        cfg: the configuration (the env's).
        **kwargs: forwarded to :class:`TwinReplanner`.
    """

    name = "planner-twin"

    def __init__(self, cfg: Config, **kwargs: Any) -> None:
        self.cfg = cfg
        self.kwargs = kwargs
        self.core: TwinReplanner | None = None

    def reset(self, env: Any) -> None:
        """Start an episode with an empty plan."""
        sim = _sim(env)
        users_m = sim.scene.users_m  # the GU positions only, never the buildings
        self.core = TwinReplanner(sim.cfg, users_m, **self.kwargs)
        self.guard = Guard(sim.cfg, "strict")

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """Follow the current plan (replanning on news), never into unsensed cells."""
        sim = _sim(env)
        if self.core is None:
            raise ValueError("call reset(env) before act()")
        if sim.target_user() >= 0 and self.core.is_stuck(sim):
            self.core.force_replan()
            return self.guard.escape(sim)
        return self.guard.action(sim, self.core.target_point(sim))


def make_planner(name: str, cfg: Config) -> Policy:
    """The planner policy ``name`` (one of :data:`PLANNERS`) for config ``cfg``.

    Raises:
        ValueError: for an unknown name.
    """
    if name == "planner-oracle":
        return OraclePlanner(cfg)
    if name == "planner-twin":
        return TwinPlanner(cfg)
    raise ValueError(f"unknown planner {name!r}; allowed: {', '.join(PLANNERS)}")
