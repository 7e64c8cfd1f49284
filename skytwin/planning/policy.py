"""The planners as policies: ``reset(env)`` after ``env.reset()``, then ``act(obs, env)``.

These thin adapters read the simulator behind the env (``env.unwrapped.sim``); the
planning itself is numpy-only. ``planner-oracle`` reads the true city (``sim.scene``) and
tries its candidates on copies of the episode before it flies (clairvoyant,
:mod:`skytwin.planning.portfolio`); ``planner-twin`` and ``planner-free`` read only the
twin map. All fly under the env's shield like any policy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.planning.freespace import FreeSpaceReplanner
from skytwin.planning.guard import Guard
from skytwin.planning.oracle import RouteFollower, plan_oracle
from skytwin.planning.portfolio import Candidate, Flight, best_flight, portfolio
from skytwin.planning.twin import TwinReplanner
from skytwin.policy import Policy

PLANNERS = ("planner-oracle", "planner-oracle-energy", "planner-twin", "planner-free")


def _sim(env: Any) -> Any:
    sim = getattr(getattr(env, "unwrapped", env), "sim", None)
    if sim is None:
        raise ValueError("the env has no simulator: call env.reset() before the policy's reset")
    return sim


class OraclePlanner:
    """The clairvoyant reference (``planner-oracle``): see :mod:`skytwin.planning.portfolio`.

    It reads the true city and, before the first slot, flies every candidate of its
    portfolio (its own plan, :class:`OwnPlan`, serving on the move, the replanners and
    each scripted method, with and without the whole city in the twin) to the end on
    copies of the episode's simulator; then it commands the completed flight of fewest
    slots.

    Args:
        cfg: the configuration (the env's).
        **plan_kwargs: forwarded to :func:`plan_oracle` (its own plan).

    Attributes (after ``reset``): ``flight``, the chosen replay; ``replays``, every
    candidate's (its label, slots, completed).
    """

    name = "planner-oracle"

    def __init__(self, cfg: Config, **plan_kwargs: Any) -> None:
        self.cfg = cfg
        self.plan_kwargs = plan_kwargs
        self.flight: Flight | None = None
        self.replays: list[Flight] = []

    def candidates(self, sim: Any) -> list[Candidate]:
        """The portfolio for ``sim``'s episode.

        Full-map versions with noise-free sensing; under noisy sensing the learned
        policies in their own shield modes.
        """
        exact = sim.twin.exact
        plan = lambda: OwnPlan(self.cfg, **self.plan_kwargs)  # noqa: E731
        replanners = {name: _maker(name, self.cfg) for name in REPLANNERS}
        return portfolio(
            plan, sim.shield_mode, exact, self.cfg, True, replanners, own_modes=not exact
        )

    objective = "time"
    """What the chosen flight minimises (``portfolio.OBJECTIVES``)."""

    def reset(self, env: Any) -> None:
        """Choose the flight: every candidate flown ahead on copies of the episode.

        Under noisy sensing the reference's own flight (and so every replay on a copy of
        it) is vetoed by no obstacle in the twin: it knows the city, so a false alarm of
        the noisy twin does not stop it (a move into a building is still a crash).
        """
        sim = _sim(env)
        if not sim.twin.exact:
            sim.obstacle_vetoes = False
        self._slot = 0
        self.live: OwnPlan | None = None
        self.flight, self.replays = best_flight(
            getattr(env, "unwrapped", env), self.candidates(sim), self.objective
        )

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """The chosen flight's action of this slot (hover after its end).

        Where the episode departs from the look-ahead (the UAV is not where the flight
        was: other UAVs of a fleet moved), the own plan flies live from here on.
        """
        if self.flight is None:
            raise ValueError("call reset(env) before act()")
        i, self._slot = self._slot, self._slot + 1
        if self.live is None and self._departed(env, i):
            self.live = OwnPlan(self.cfg, **self.plan_kwargs)
            self.live.reset(env)
        if self.live is not None:
            return self.live.act(obs, env)
        return self.flight.actions[i] if i < self.flight.slots else np.array([-1.0, 0.0, 0.0])

    def _departed(self, env: Any, slot: int) -> bool:
        """True when the UAV is not where the chosen flight was at the start of ``slot``."""
        if slot > self.flight.slots:
            return False
        return not np.array_equal(np.asarray(_sim(env).position_m), self.flight.positions_m[slot])


class OwnPlan:
    """The oracle's own plan (:mod:`skytwin.planning.oracle`), flown live: a candidate.

    Args:
        cfg: the configuration (the env's).
        **plan_kwargs: forwarded to :func:`plan_oracle`.
    """

    name = "planner-oracle-plan"

    def __init__(self, cfg: Config, **plan_kwargs: Any) -> None:
        self.cfg = cfg
        self.plan_kwargs = plan_kwargs
        self.follower: RouteFollower | None = None

    def reset(self, env: Any) -> None:
        """Plan the whole mission on the true city of the env's episode.

        When no altitude gives every GU a service point (a GU hemmed in by buildings
        above the ceiling), the route serves the GUs that have one and the mission
        fails honestly (:func:`plan_reachable`), instead of the evaluation stopping.
        """
        sim = _sim(env)
        route = plan_reachable(sim.cfg, sim.scene, **self.plan_kwargs)
        self.follower = RouteFollower(route, sim.cfg.uav.v_max_mps * sim.cfg.slot.slot_s)
        self.guard = Guard(sim.cfg, sim.shield_mode)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """Follow the route, shortened by the guard in the env's shield view."""
        sim = _sim(env)
        if self.follower is None:
            raise ValueError("call reset(env) before act()")
        return self.guard.action(sim, self.follower.target_point(sim.position_m, sim.served))


def plan_reachable(cfg: Config, scene: Any, **plan_kwargs: Any) -> Any:
    """:func:`plan_oracle`, or the oracle's route over the GUs that can be served.

    When some GU has no reachable service point, the route serves the others (visits
    renumbered to the scene's GU indices).
    """
    from skytwin.planning.oracle import fallback_altitudes_m, reachable_users
    from skytwin.world.scene import Scene

    try:
        return plan_oracle(cfg, scene, **plan_kwargs)
    except ValueError:
        keep = reachable_users(cfg, scene, fallback_altitudes_m(cfg))
        if not keep:
            raise
        sub = Scene(scene.box_min_m, scene.box_max_m, scene.users_m[keep], scene.seed)
        route = plan_oracle(cfg, sub, **plan_kwargs)
        for visit in route.visits:
            visit.user = keep[visit.user]
        return route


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


class FreeSpacePlanner(TwinPlanner):
    """Free-space replanner (``planner-free``); see :mod:`skytwin.planning.freespace`.

    Executes in the env's own shield view (``twin``: unknown cells free; ``strict``:
    never into an unsensed cell), where :class:`TwinPlanner` is always strict.
    """

    name = "planner-free"

    def reset(self, env: Any) -> None:
        """Start an episode with an empty plan, guarded in the env's shield view."""
        sim = _sim(env)
        self.core = FreeSpaceReplanner(sim.cfg, sim.scene.users_m, **self.kwargs)
        self.guard = Guard(sim.cfg, sim.shield_mode)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        """Below the sensor horizon climb straight up first; then follow the plan."""
        sim = _sim(env)
        if self.core is None:
            raise ValueError("call reset(env) before act()")
        floor = min(self.core.altitudes_m)
        pos = np.asarray(sim.position_m, dtype=float)
        if pos[2] < floor - 1.0 and sim.target_user() >= 0:
            return self.guard.action(sim, pos + np.array([0.0, 0.0, floor - pos[2]]))
        return super().act(obs, env)


class EnergyOraclePlanner(OraclePlanner):
    """The least-energy reference (``planner-oracle-energy``): :mod:`skytwin.planning.frugal`.

    Clairvoyant as :class:`OraclePlanner`; it commands the completed flight of least
    energy among the time portfolio and its rules flown again at the range and endurance
    speeds.
    """

    name = "planner-oracle-energy"
    objective = "energy"

    def candidates(self, sim: Any) -> list[Candidate]:
        """The time portfolio plus its rules slowed to the frugal speeds."""
        from skytwin.planning.frugal import energy_portfolio

        return energy_portfolio(super().candidates(sim), self.cfg)


REPLANNERS = ("planner-twin", "planner-free")
"""The replanning methods the reference flies as candidates (as they fly)."""


def _maker(name: str, cfg: Config) -> Callable[[], Policy]:
    return lambda: make_planner(name, cfg)


def make_planner(name: str, cfg: Config) -> Policy:
    """The planner policy ``name`` (one of :data:`PLANNERS`) for config ``cfg``.

    Raises:
        ValueError: for an unknown name.
    """
    if name == "planner-oracle":
        return OraclePlanner(cfg)
    if name == "planner-oracle-energy":
        return EnergyOraclePlanner(cfg)
    if name == "planner-twin":
        return TwinPlanner(cfg)
    if name == "planner-free":
        return FreeSpacePlanner(cfg)
    raise ValueError(f"unknown planner {name!r}; allowed: {', '.join(PLANNERS)}")
