"""A fleet over one city: N single-UAV worlds, one (shared) twin, no UAV near another.

Docs/design.md section 9. Each UAV k is a single-UAV env of the method
(``skytwin.env.factory.make_env``) on the same city, with its own GUs (the fleet schedule
of :mod:`skytwin.fleet.assign`, in that order), its own start
(:func:`~skytwin.fleet.separation.start_positions_m`), its own radio link (orthogonal
channels: no interference between UAVs; each UAV relays the BS's data over its own
backhaul at the single-UAV rates, TDMA among its own GUs) and its own reward. What the
fleet adds:

* **One twin.** With ``fleet.shared_twin`` (and a method with a twin: shield ``twin``
  or ``strict``) every UAV senses into one map and every UAV's shield and state read
  it: a building one UAV has seen is known to all. Otherwise each UAV keeps its own
  (``snapshot`` methods have no twin, so they never share).
* **Separation.** In a slot the UAVs move in index order; with a twin (shield ``twin``
  or ``strict``) the DT server also cancels a move that would come closer than the
  separation to another UAV, against the moves already made this slot and the
  positions of the UAVs still to move (which are checked against it in turn), with
  both moving at once over the slot (:func:`~skytwin.fleet.separation.min_distance_m`).
  Two UAVs closer than ``fleet.crash_distance_m`` in a slot collide: one crash each.
* **The mission** ends when every UAV has served its GUs (or at ``slot.max_slots``);
  its time is the last UAV's.

With one UAV the fleet is exactly the single-UAV flight (same env, same reset, the
env's own schedule).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skytwin.agents.policies import load_policy
from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.fleet.separation import (
    min_distance_m,
    move_violates,
    separation_m,
    start_positions_m,
)
from skytwin.methods import Method
from skytwin.world.scene import Scene

SUM_KEYS = (
    "gus_served", "averted_collisions", "crashes", "path_length_m", "episode_return", "energy_j",
)  # fmt: skip


def uav_seeds(seed: int | None, n: int) -> list[int | None]:
    """Episode seeds of the UAVs: ``seed`` for UAV 0, independent draws for the rest."""
    if seed is None:
        return [None] * n
    spawned = np.random.SeedSequence(seed).spawn(n - 1)
    return [seed] + [int(s.generate_state(1)[0]) for s in spawned]


class Fleet:
    """N UAVs of one method flying one scene (see the module docstring).

    Args:
        method: the registry entry every UAV flies.
        cfg: the config (``fleet`` section: N, sharing, separation, starts).
        policy_path: policy file of a learned method (default ``models/<name>.pt``).
        with_policies: load each UAV's policy (False: the caller acts, as in the
            PettingZoo env).
    """

    def __init__(
        self,
        method: Method,
        cfg: Config,
        policy_path: str | None = None,
        with_policies: bool = True,
    ) -> None:
        self.method, self.cfg, self.policy_path = method, cfg, policy_path
        self.with_policies = with_policies
        self.n = cfg.fleet.n_uavs
        self.starts_m = start_positions_m(cfg)
        self.sep_m = separation_m(cfg)
        self.enforce = method.shield in ("twin", "strict")
        self.shared = cfg.fleet.shared_twin and method.shield != "snapshot"
        self._envs: dict[tuple, Any] = {}
        self._learned = None

    # -- reset ---------------------------------------------------------------------
    def reset(self, scene: Scene, seed: int | None = None) -> dict[int, np.ndarray]:
        """Split the GUs, reset every UAV's env on the scene; the first observations."""
        from skytwin.fleet.assign import assign_min_max

        self._check_starts(scene)
        self.scene, self.t = scene, 0
        self._moves: dict[int, tuple] = {}
        if self.n == 1:
            orders: list[tuple[int, ...]] = [tuple(range(scene.n_users))]
        else:
            rng = np.random.default_rng(seed)
            orders = list(assign_min_max(scene.users_m, self.starts_m, rng, self.cfg).orders)
        self.orders = orders
        self.envs, self.policies, obs = {}, {}, {}
        for k, (order, s) in enumerate(zip(orders, uav_seeds(seed, self.n), strict=True)):
            if order:
                obs[k] = self._reset_uav(k, order, s)
        self.idle = [k for k in range(self.n) if k not in self.envs]
        if self.shared and len(self.envs) > 1:
            twin = self.envs[min(self.envs)].unwrapped.sim.twin
            for k in sorted(self.envs)[1:]:
                self.envs[k].unwrapped.sim.use_twin(twin)
        for k, env in self.envs.items():
            env.unwrapped.sim.fleet_veto = self._veto(k) if self.enforce and self.n > 1 else None
        self.done = {k: False for k in self.envs}
        self.final: dict[int, dict] = {}
        self.uav_crashes = 0
        self.trails = {k: [tuple(self.starts_m[k])] for k in range(self.n)}
        self.served_slot: dict[int, int] = {}
        """GU (index in the scene) -> the slot in which it was served."""
        return obs

    def _check_starts(self, scene: Scene) -> None:
        """Every start keeps the UAV clearance from every building (else ValueError)."""
        c = self.cfg.uav.clearance_m
        lo, hi = scene.box_min_m - c, scene.box_max_m + c
        for k, p in enumerate(self.starts_m[1:], start=1):
            inside = np.all((p >= lo) & (p <= hi), axis=1)
            if inside.any():
                raise ValueError(
                    f"fleet: UAV {k} would start at {p.tolist()} m, within {c:g} m of building "
                    f"{int(np.flatnonzero(inside)[0])}; change fleet.start_spacing_m or the start"
                )

    def _reset_uav(self, k: int, order: tuple[int, ...], seed: int | None) -> np.ndarray:
        users = self.scene.users_m[list(order)]
        changes = {"mission.n_users": len(order), "uav.start_m": tuple(self.starts_m[k])}
        cfg = self.cfg.override(changes)
        key = (k, len(order))
        if key not in self._envs:
            self._envs[key] = make_env(self.method, cfg)
        env = self._envs[key]
        scene = Scene(self.scene.box_min_m, self.scene.box_max_m, users, self.scene.seed)
        options: dict[str, Any] = {"scene": scene if self.n > 1 else self.scene}
        if self.n > 1:
            options["schedule"] = np.arange(len(order))
        obs, _ = env.reset(seed=seed, options=options)
        self.envs[k] = env
        if self.with_policies:
            self.policies[k] = self._policy(cfg)
            self.policies[k].reset(env)
        return obs

    def _policy(self, cfg: Config):
        if self.method.learned:  # memoryless: one for the whole fleet
            if self._learned is None:
                self._learned = load_policy(self.method, cfg, self.policy_path)
            return self._learned
        return load_policy(self.method, cfg, self.policy_path)

    # -- the slot --------------------------------------------------------------------
    def position(self, k: int) -> tuple:
        """UAV k's position now [m]."""
        if k in self.envs:
            return tuple(self.envs[k].unwrapped.sim.position_m)
        return tuple(self.starts_m[k])

    def _veto(self, k: int):
        def veto(p: tuple, q: tuple) -> bool:
            others = [self._moves.get(j, (self.position(j),) * 2) for j in range(self.n) if j != k]
            return move_violates(p, q, others, self.sep_m)

        return veto

    def step(self, actions: dict[int, np.ndarray]) -> dict[int, tuple]:
        """One slot: every UAV still flying moves in index order.

        Returns:
            Per flying UAV, its env's ``(obs, reward, terminated, truncated, info)``.
        """
        self._moves = {}
        out = {}
        for k in sorted(self.envs):
            if self.done[k]:
                continue
            p = self.position(k)
            step = self.envs[k].step(actions[k])
            self._moves[k] = (p, self.position(k))
            out[k] = step
            if step[2] or step[3]:
                self.done[k] = True
                self.final[k] = step[4]
        self._count_collisions()
        self.t += 1
        for k in range(self.n):
            self.trails[k].append(self.position(k))
        for k, env in self.envs.items():
            for local in np.flatnonzero(env.unwrapped.sim.served):
                self.served_slot.setdefault(self.orders[k][local], self.t)
        return out

    def _count_collisions(self) -> None:
        moves = [self._moves.get(k, (self.position(k),) * 2) for k in range(self.n)]
        for a in range(self.n):
            for b in range(a + 1, self.n):
                if min_distance_m(*moves[a], *moves[b]) < self.cfg.fleet.crash_distance_m:
                    self.uav_crashes += 1

    @property
    def finished(self) -> bool:
        """Every UAV has ended its episode."""
        return all(self.done.values())

    def act(self, obs: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
        """Each flying UAV's action from its policy."""
        return {k: self.policies[k].act(o, self.envs[k]) for k, o in obs.items()}

    # -- the outcome -----------------------------------------------------------------
    def metrics(self) -> dict[str, Any]:
        """The fleet's mission metrics (keys as a single UAV's, plus the fleet's)."""
        from skytwin.rollout import fly_metrics

        per = {k: fly_metrics(self.final[k]) for k in sorted(self.final)}
        if self.n == 1:
            return per[0] | {"uav_crashes": 0} | self._known_share()
        flown = list(per.values())
        completed = all(m["completed"] for m in flown) and self.uav_crashes == 0
        out: dict[str, Any] = {k: sum(m[k] for m in flown) for k in SUM_KEYS}
        out["crashes"] += 2 * self.uav_crashes
        out["slots"] = max(m["slots"] for m in flown)
        out["mission_time_s"] = max(m["mission_time_s"] for m in flown) if completed else None
        out["completed"] = completed
        bits = sum(m["bits_per_j"] * m["energy_j"] for m in flown if m["bits_per_j"] is not None)
        out["bits_per_j"] = bits / out["energy_j"] if out["energy_j"] > 0 else None
        out["out_of_energy"] = any(m["out_of_energy"] for m in flown)
        out["uav_crashes"] = self.uav_crashes
        out["n_uavs"], out["idle_uavs"] = self.n, len(self.idle)
        out["per_uav"] = [per.get(k) for k in range(self.n)]
        return out | self._known_share()

    def _known_share(self) -> dict[str, float]:
        """Share of the building cells the fleet knows: union of the maps, and per UAV."""
        sims = [self.envs[k].unwrapped.sim for k in sorted(self.envs)]
        building = sims[0].true_height_m > 0
        total = max(int(building.sum()), 1)
        each = [float((s.known & building).sum() / total) for s in sims]
        union = np.logical_or.reduce([s.known for s in sims])
        return {
            "building_cells_known_share": float((union & building).sum() / total),
            "building_cells_known_share_per_uav": float(np.mean(each)),
        }


def fly_fleet(fleet: Fleet, scene: Scene, seed: int | None = None, on_step=None) -> dict:
    """Fly one deterministic fleet mission on ``scene``; its metrics.

    ``on_step(fleet)`` is called after the reset and after every slot.
    """
    obs = fleet.reset(scene, seed)
    if on_step:
        on_step(fleet)
    while not fleet.finished:
        steps = fleet.step(fleet.act(obs))
        obs = {k: s[0] for k, s in steps.items() if not (s[2] or s[3])}
        if on_step:
            on_step(fleet)
    return fleet.metrics()
