"""The paper's MDP as a Gymnasium environment: ``skytwin/Lawn-v0``."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from skytwin.config import Config
from skytwin.energy import usable_battery_j
from skytwin.env.observation import ObservationBuilder
from skytwin.env.reward import reward_terms
from skytwin.scheduling import SOLVERS, solve
from skytwin.simulator import SHIELD_MODES, Simulator
from skytwin.world.city import generate_scene
from skytwin.world.scene import Scene

METRIC_NAMES = (
    "episode_return",
    "slots",
    "mission_time_s",
    "gus_served",
    "averted_collisions",
    "crashes",
    "path_length_m",
    "energy_j",
    "bits_per_j",
    "out_of_energy",
    "completed",
)
"""The episode metrics (``LawnEnv.episode_metrics``); ``energy_j``: propulsion and
communication energy spent (``skytwin.energy``), ``bits_per_j``: data delivered (each
GU's up to its demand) per joule, ``out_of_energy``: the battery ran out (``uav.battery_wh``)."""


def check_shield(shield: str) -> str:
    """Return ``shield`` if it is one of SHIELD_MODES, else raise a clear ValueError."""
    if shield not in SHIELD_MODES:
        raise ValueError(f"shield = {shield!r} is not a shield mode; allowed: {list(SHIELD_MODES)}")
    return shield


def check_action(action: np.ndarray) -> None:
    """Raise a ValueError naming the action unless it is 3 finite numbers (no NaN, no inf)."""
    values = np.asarray(action, dtype=float).ravel().tolist()
    if len(values) != 3 or not all(map(math.isfinite, values)):
        raise ValueError(f"action must be 3 finite numbers in [-1, 1] (no NaN/inf), got {action!r}")


def scenario_config(
    config: Config | None = None,
    users: int | None = None,
    buildings: int | None = None,
    obstacle_ratio: float | None = None,
    data_mbit: float | None = None,
    scheduler: str | None = None,
) -> Config:
    """The config with the env's keyword arguments applied (None keeps the config's value).

    ``buildings`` sets a building count (and clears any obstacle ratio); ``obstacle_ratio``
    sets a volume ratio instead. Giving both is an error.
    """
    if buildings is not None and obstacle_ratio is not None:
        raise ValueError(
            f"give buildings ({buildings!r}) or obstacle_ratio ({obstacle_ratio!r}), not both"
        )
    changes: dict[str, Any] = {}
    if users is not None:
        changes["mission.n_users"] = users
    if buildings is not None:
        changes.update({"city.n_buildings": buildings, "city.obstacle_ratio": None})
    if obstacle_ratio is not None:
        changes["city.obstacle_ratio"] = obstacle_ratio
    if data_mbit is not None:
        changes["mission.data_mbit"] = data_mbit
    if scheduler is not None:
        changes["scheduler.method"] = scheduler
    cfg = config if config is not None else Config()
    cfg = cfg.override(changes) if changes else cfg
    if cfg.scheduler.method not in SOLVERS:
        raise ValueError(
            f"scheduler = {cfg.scheduler.method!r} is unknown; allowed: {', '.join(SOLVERS)}"
        )
    return cfg


def plan_schedule(cfg: Config, users_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Visiting order (K,) of the GUs by ``cfg.scheduler.method`` from the UAV start."""
    start_m = np.asarray(cfg.uav.start_m, dtype=float)
    result = solve(cfg.scheduler.method, users_m, start_m, rng, cfg.scheduler)
    return np.asarray(result.order, dtype=int)


def mixed_scene(cfg: Config, ratio_range: tuple[float, float], rng: np.random.Generator) -> Scene:
    """A city whose obstacle ratio is drawn uniformly from ``ratio_range``, all from ``rng``.

    A training city of a method with ``train_obstacle_ratio``: the ratio, then the city,
    from the mission's own stream (so a resumed run draws the same cities).
    """
    low, high = ratio_range
    ratio = float(rng.uniform(low, high))
    return generate_scene(cfg.override({"city.obstacle_ratio": ratio}), rng)


def episode(
    cfg: Config, rng: np.random.Generator, options: dict[str, Any]
) -> tuple[Scene, np.ndarray]:
    """A reset's scene and schedule: ``options["scene"]`` or a fresh city from ``rng``.

    ``options["schedule"]`` (a permutation) if given, else the planned visiting order.
    """
    unknown = sorted(set(options) - {"scene", "schedule"})
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; allowed: scene, schedule")
    scene = options.get("scene")
    if scene is None:
        scene = generate_scene(cfg, rng)
    elif not isinstance(scene, Scene):
        raise ValueError(f"options['scene'] must be a skytwin Scene, got {type(scene)!r}")
    elif scene.n_users != cfg.mission.n_users:
        raise ValueError(
            f"options['scene'] has {scene.n_users} GUs but the config has mission.n_users"
            f" = {cfg.mission.n_users}; pass users={scene.n_users} to the env"
        )
    schedule = options.get("schedule")
    if schedule is None:
        schedule = plan_schedule(cfg, scene.users_m, rng)
    return scene, np.asarray(schedule, dtype=int)


class LawnEnv(gym.Env):
    """One UAV relays a base station's data to K ground users in an unknown city.

    ## Description
    The paper's MDP (section IV-B) over the world of docs/design.md section 2. Each episode
    is one mission: a city of axis-aligned buildings the UAV does not know, K GUs on the
    ground and a visiting order (the schedule) from ``cfg.scheduler.method``. Each slot
    (1.2 s) the UAV flies, a safety shield may veto the move, the UAV senses the
    buildings around it (ISAC), and serves one GU by TDMA. The env only wires
    ``skytwin.simulator.Simulator`` (the world), ``skytwin.env.observation`` (the state)
    and ``skytwin.env.reward`` (the reward) together.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: (speed, vertical angle, horizontal angle), mapped
    linearly to v in [0, v_max], psi_ver in [0, pi] (from +z), psi_hor in [0, 2 pi]
    (from +x). Out-of-range values are clipped; NaN or inf raises ValueError.

    ## Observation Space
    ``Box(-1, 1, (2, m, n), float32)`` (100 x 100 by default, cells ``[ix, iy]``):
    S1 = APF of the unserved GUs (``mu_k (d - J_dp) / (K J_dp)`` within J_dp of GU k,
    mu_k = K for the first scheduled GU, K-1 for the next, ...) plus a disk of value
    z / z_max over the communication footprint (radius z tan beta_com), clipped;
    S2 = building heights the shield sees / area height on their cells, elsewhere a
    disk of value z / z_max over the sensing footprint (radius z tan beta_sen).

    ## Rewards
    r^t = g(r1 + ... + r6) (+ r7 on the completing slot), g(x) = 2 / (1 + e^-x) - 1:
    r1 = -w1 for an averted move or a crash; r2 = -w2 when v < J_vr v_max;
    r3 = -w3 t; r4 = w4 R_uk [Mbit/s] + b4 when a GU receives data; r5 on the change
    of 3-D distance to the slot's target GU, Dd = d^{t-1} - d^t: w51 |Dd| if Dd > J_dr,
    w52 |Dd| if |Dd| <= J_dr, -w51 |Dd| if Dd < -J_dr; r6 = w6 DS for DS > 0 newly
    covered cells, else -w6; r7 = w7 - t_f. ``info["reward_terms"]`` has r1..r7,
    "shaped" (g) and "total" (the reward returned).

    ## Starting State
    The UAV at ``cfg.uav.start_m`` (10, 10, 20 m) after one sensing; no GU served.
    ``reset(seed=...)`` draws a fresh city and GUs from ``self.np_random`` (the twin's
    generated environments) and plans its schedule; ``reset(options={"scene": scene})``
    runs a given scene, with ``options["schedule"]`` (a permutation) if given.

    ## Episode End
    Terminated when every GU has received its data. Truncated when t reaches
    ``cfg.slot.max_slots`` (T = 500). The registration's ``max_episode_steps=500`` is
    the same T, so gymnasium's TimeLimit and the env agree; with another T pass
    ``max_episode_steps=cfg.slot.max_slots`` to ``gymnasium.make`` as well.
    With a battery (``uav.battery_wh``), a slot that leaves the energy spent above the
    usable part (``skytwin.energy.usable_battery_j``) without completing the mission
    ends it, terminated and ``out_of_energy``.
    A crash ends the episode (terminated, not completed) when ``uav.on_crash = "end"``;
    with ``"stay"`` (the default, the ``paper`` suite) it does not. The final info
    carries ``episode_metrics`` and
    the same numbers as top-level keys: episode_return, slots, mission_time_s (t_f
    delta_s, nan unless completed), gus_served, averted_collisions, crashes,
    path_length_m, energy_j, bits_per_j, out_of_energy, completed (all served and no
    crash).

    ## Arguments
    - ``shield``: ``"twin"`` (DT-assisted: shield and S2 use every cell revealed so
      far), ``"snapshot"`` (without DT: only the cells of the latest sensing) or
      ``"strict"`` (twin, and every unrevealed cell counts as an obstacle; no crash).
    - ``config``: a whole ``skytwin.config.Config`` (default: the paper's values).
    - ``users``, ``buildings`` or ``obstacle_ratio``, ``data_mbit`` [Mbit],
      ``scheduler`` (method name): override the config's scenario.
    - ``render_mode``: None or ``"rgb_array"`` (a top view, see ``skytwin.env.render``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(
        self,
        shield: str = "twin",
        config: Config | None = None,
        users: int | None = None,
        buildings: int | None = None,
        obstacle_ratio: float | None = None,
        data_mbit: float | None = None,
        scheduler: str | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.shield = check_shield(shield)
        self.cfg = scenario_config(config, users, buildings, obstacle_ratio, data_mbit, scheduler)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: None, 'rgb_array'")
        self.render_mode = render_mode
        shape = (2, self.cfg.area.grid_m, self.cfg.area.grid_n)
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, shape, np.float32)
        self._builder = ObservationBuilder(self.cfg)
        self._usable_j = usable_battery_j(self.cfg.uav)
        self.sim: Simulator | None = None
        self.last_outcome = None
        self._return = 0.0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a mission on a fresh scene (or ``options["scene"]``); see the class doc.

        ``options["simulator"]`` (alone): start on that simulator, a fork of another
        episode at its slot 0 (:meth:`Simulator.fork`; the clairvoyant reference flies
        its candidates so), instead of building one.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        sim = options.pop("simulator", None)
        if sim is None:
            scene, schedule = self._episode(options)
            sim = Simulator(self.cfg, scene, schedule, self.shield, self.np_random)
        elif options or not isinstance(sim, Simulator) or sim.t != 0:
            raise ValueError(
                "options['simulator'] must be a Simulator at slot 0, given alone; got "
                f"{type(sim).__name__} with {sorted(options)}"
            )
        elif sim.shield_mode != self.shield:
            raise ValueError(
                f"options['simulator'] flies shield mode {sim.shield_mode!r}, this env "
                f"{self.shield!r}: fork it in this mode (Simulator.fork(shield_mode=...))"
            )
        self.sim, scene = sim, sim.scene
        tallest_m = float(scene.box_max_m[:, 2].max(initial=0.0))
        self._builder.reset(scene.users_m, self.sim.schedule, tallest_m)
        self._return = 0.0
        info = {"served": 0, "averted": False, "crash": False}
        info["target_user"] = self.sim.target_user()
        return self._observe(), info

    def _episode(self, options: dict[str, Any]) -> tuple[Scene, np.ndarray]:
        return episode(self.cfg, self.np_random, options)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Run one slot; returns (s^{t+1}, r^t, terminated, truncated, info)."""
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        check_action(action)
        outcome = self.sim.step(action)
        self.last_outcome = outcome  # what happened in the slot, for diagnostics
        terms = reward_terms(outcome, self.cfg)
        self._return += terms["total"]
        lost = bool(outcome.crash) and self.cfg.uav.on_crash == "end"
        terminated = bool(outcome.done) or lost or self._out_of_energy()
        truncated = not terminated and outcome.t >= self.cfg.slot.max_slots
        info = self._step_info(outcome, terms)
        if self.cfg.uav.boundary == "clamp":
            info["clamps"] = self.sim.clamped_total
        if terminated or truncated:
            metrics = self.episode_metrics()
            info.update(metrics)
            info["episode_metrics"] = metrics
        return self._observe(), terms["total"], terminated, truncated, info

    def map_state(self) -> np.ndarray:
        """The paper's (2, m, n) state (S1, S2) of the current slot.

        The same whatever a wrapper (such as the ego state) shows the policy.
        """
        sim = self.sim
        return self._builder.build(sim.position_m, sim.served, sim.state_height_m())

    def _observe(self) -> np.ndarray:
        return self.map_state()

    def _step_info(self, outcome: Any, terms: dict[str, float]) -> dict[str, Any]:
        return {
            "reward_terms": terms,
            "served": int(np.count_nonzero(self.sim.served)),
            "averted": bool(outcome.averted),
            "crash": bool(outcome.crash),
            "target_user": int(outcome.target_user),
        }

    def _out_of_energy(self) -> bool:
        """The battery (if any) has run out before the mission completed."""
        sim = self.sim
        return (
            self._usable_j is not None
            and sim.energy_j > self._usable_j
            and not bool(np.all(sim.served))
        )

    def episode_metrics(self) -> dict[str, Any]:
        """docs/design.md section 3's episode metrics of the mission so far (numbers only)."""
        sim = self.sim
        all_served = bool(np.all(sim.served))
        completed = all_served and sim.crashes_total == 0
        need_bit = self.cfg.mission.data_mbit * 1e6
        bits = float(np.minimum(sim.delivered_bit, need_bit).sum())
        return {
            "episode_return": float(self._return),
            "slots": int(sim.t),
            "mission_time_s": sim.t * self.cfg.slot.slot_s if completed else math.nan,
            "gus_served": int(np.count_nonzero(sim.served)),
            "averted_collisions": int(sim.averted_total),
            "crashes": int(sim.crashes_total),
            "path_length_m": float(sim.path_length_m),
            "energy_j": float(sim.energy_j),
            "bits_per_j": bits / sim.energy_j if sim.energy_j > 0 else math.nan,
            "out_of_energy": self._out_of_energy(),
            "completed": completed,
        } | self._sensing_metrics()

    def _sensing_metrics(self) -> dict[str, Any]:
        """The twin's own numbers (``TwinMap.metrics``).

        None for perfect sensing; for noisy sensing the spurious vetoes and the occupancy
        map's precision and recall.
        """
        sim = self.sim
        return sim.twin.metrics(sim.true_height_m, sim.spurious_vetoes_total)

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 top view when ``render_mode == "rgb_array"``, else None."""
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        from skytwin.env.render import render_top_view

        return render_top_view(self.sim)
