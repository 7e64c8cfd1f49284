"""The fleet as a PettingZoo ``ParallelEnv``, for multi-agent RL over the same world.

Agents ``uav_0 .. uav_{N-1}`` (those with GUs to serve); each sees its single-UAV
env's observation (of the method's state, with the shared twin as its map) and acts in
[-1, 1]^3 in that env's frame; rewards are each UAV's single-UAV reward. An agent
leaves ``agents`` when its own episode ends (all its GUs served, or ``slot.max_slots``).
Each reset draws a new city from the env's seed stream (or takes ``options["scene"]``).
Needs ``pip install 'skytwin[marl]'`` (pettingzoo).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

try:
    from pettingzoo import ParallelEnv
except ImportError as err:  # an optional extra
    raise ImportError("skytwin.fleet.marl needs PettingZoo: pip install 'skytwin[marl]'") from err

from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.fleet.core import Fleet
from skytwin.methods import get_method
from skytwin.world.city import generate_scene


class FleetParallelEnv(ParallelEnv):
    """N UAVs of one method's env over one city (see the module docstring).

    Args:
        method: the registry method whose env (state, frame, shield) every UAV has.
        cfg: the config; ``fleet.n_uavs`` is the number of agents.
    """

    metadata = {"name": "skytwin_fleet_v0", "render_modes": []}

    def __init__(self, method: str = "dt-td3", cfg: Config | None = None) -> None:
        self.cfg = cfg or Config().override({"fleet.n_uavs": 2})
        self._method = get_method(method)
        self.fleet = Fleet(self._method, self.cfg, with_policies=False)
        self.possible_agents = [f"uav_{k}" for k in range(self.cfg.fleet.n_uavs)]
        probe = make_env(self._method, self.cfg)
        self._obs_space, self._act_space = probe.observation_space, probe.action_space
        self._rng = np.random.default_rng()
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> spaces.Space:
        """Every UAV's observation space (its single-UAV env's)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space:
        """Every UAV's action space, [-1, 1]^3."""
        return self._act_space

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new fleet mission; (observations, infos) of the agents with GUs."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        scene = (options or {}).get("scene") or generate_scene(self.cfg, self._rng)
        episode_seed = int(self._rng.integers(2**31)) if seed is None else seed
        obs = self.fleet.reset(scene, episode_seed)
        self.agents = [f"uav_{k}" for k in sorted(obs)]
        return {f"uav_{k}": o for k, o in obs.items()}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        """One slot for every agent still flying; the five PettingZoo dicts."""
        steps = self.fleet.step({int(a.split("_")[1]): act for a, act in actions.items()})
        out: tuple[dict, dict, dict, dict, dict] = ({}, {}, {}, {}, {})
        for k, (o, r, term, trunc, info) in steps.items():
            a = f"uav_{k}"
            for d, v in zip(out, (o, float(r), bool(term), bool(trunc), info), strict=True):
                d[a] = v
        self.agents = [a for a in self.agents if not (out[2][a] or out[3][a])]
        return out
