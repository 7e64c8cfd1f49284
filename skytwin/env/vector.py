"""N missions stepped together: the vector entry point of ``skytwin/Lawn-v0``.

``gymnasium.make_vec("skytwin/Lawn-v0", num_envs=N, vectorization_mode="vector_entry_point",
shield=..., state=...)`` (or ``skytwin.env.factory.make_vec_env(method, cfg, N)``, by method
name like ``make_env``) returns a :class:`LawnVectorEnv`: the env that
``skytwin.env.factory.make_env`` builds for a method (the world, the state, the frame, the
substituting shield, the reward), for N cities at once. The hot path works on arrays over
the batch (:mod:`skytwin.env.batch_world`, :mod:`skytwin.env.batch_state`,
:mod:`skytwin.env.batch_reward`); only a reset (a new city and its schedule) and the
fading draw of a served slot are per mission, each from that mission's own ``Generator``
so that mission i follows the single env seeded alike, transition for transition
(tests/test_vector_env.py).

Autoreset: Gymnasium 1.x's default, ``AutoresetMode.NEXT_STEP``, as ``SyncVectorEnv``
does it: the step that ends mission i returns its last observation and its final info;
the next step ignores mission i's action and returns the first observation of a fresh
city (reward 0, neither terminated nor truncated, the reset's info). A reset after the
first draws from the mission's stream, without options, as ``SyncVectorEnv``'s
``env.reset()`` does. ``reset(seed=s)`` seeds mission i with ``s + i`` (a list gives one
seed a mission); ``options`` may hold ``scene`` and ``schedule`` (every mission flies
them), ``reset_mask``, and ``obstacle_ratio_range`` (low, high): this reset's cities and
those of the autoresets after it (until the next ``reset``) are
``skytwin.env.lawn.mixed_scene`` draws from each mission's stream, the cities a method
with ``train_obstacle_ratio`` trains on (``skytwin.learning.method_run.training_scene``).

Infos are Gymnasium's vector infos, key for key what ``SyncVectorEnv`` builds from the
single envs: an array over the batch per key with a ``_key`` mask of the missions that
have it (nested for ``reward_terms`` and ``episode_metrics``).

Covered: states ``maps`` (the paper's), ``ego``, ``ego-link``, ``ego-near``, ``ego-seen``;
shields ``twin``, ``snapshot``, ``strict``; frames ``absolute``, ``target``, ``cone``,
``narrow`` (the ego states always fly the target frame, as ``EgoWrapper``); the
substituting shield; ``uav.boundary`` veto and clamp, ``uav.on_crash`` stay and end,
both ``radio.footprint`` readings and every suite's config; rewards ``paper``,
``progress``, ``progress-time``, ``paper-approach``. Refused with an error naming it:
residual actions (the rule is a per-mission Python policy), the ``maps-veto`` state,
noisy sensing (``sensing.model = "isac"``) and rendering.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from skytwin.config import Config
from skytwin.energy import usable_battery_j
from skytwin.env.batch_reward import paper_with_approach, progress_rewards, reward_terms
from skytwin.env.batch_state import BatchMaps, ego_states, memory_rows
from skytwin.env.batch_substitute import substitute_actions
from skytwin.env.batch_world import BatchWorld
from skytwin.env.ego_state import FRESH_MEMORY, ego_dim
from skytwin.env.frame import FRAME_WIDTH_RAD
from skytwin.env.lawn import METRIC_NAMES, check_shield, episode, mixed_scene, scenario_config
from skytwin.env.progress_reward import APPROACH_FOR_R5, WEIGHTS
from skytwin.env.substitute import COUNT_KEYS, MARGIN_M

EGO_PARTS = {
    "ego": (False, False, False),
    "ego-link": (True, False, False),
    "ego-near": (True, True, False),
    "ego-seen": (True, True, True),
}
"""The ego states' parts (link, near, seen), as ``skytwin.env.factory.make_env`` wraps them."""

STATES = ("maps", *EGO_PARTS)
"""The states the batched env draws."""

REWARDS = ("paper", *(n for n, w in WEIGHTS.items() if not w.energy_cost_per_kj), APPROACH_FOR_R5)
"""The rewards the batched env pays (not yet those that charge the slot's energy)."""

NOT_BATCHED = {"state": ("maps-veto",), "residual": "residual actions (ResidualRule)"}
"""What the single env's wrappers offer that is not batched yet (refused by name)."""


def check_axes(state: str, frame: str | None, reward: str, residual: str | None) -> float:
    """The heading frame's width [rad] (0: absolute); ValueError for what is not batched."""
    if residual is not None:
        raise ValueError(
            f"residual = {residual!r}: residual actions are not batched yet (the rule is a"
            " per-mission Python policy); fly them with skytwin.env.factory.make_env"
        )
    if state not in STATES:
        raise ValueError(f"state = {state!r} is not batched; batched states: {', '.join(STATES)}")
    if reward not in REWARDS:
        raise ValueError(
            f"reward = {reward!r} is not batched; batched rewards: {', '.join(REWARDS)}"
        )
    if state in EGO_PARTS:
        if frame not in (None, "target"):
            raise ValueError(f"the ego states fly the target frame; got frame = {frame!r}")
        return math.pi
    if frame in (None, "absolute"):
        return 0.0
    if frame not in FRAME_WIDTH_RAD:
        allowed = ", ".join(("absolute", *FRAME_WIDTH_RAD))
        raise ValueError(f"frame = {frame!r}; allowed: {allowed}")
    return FRAME_WIDTH_RAD[frame]


class LawnVectorEnv(VectorEnv):
    """N missions of one method's env, stepped together (module docstring).

    Args:
        num_envs: N.
        shield: ``"twin"``, ``"snapshot"`` or ``"strict"``.
        config: the configuration (default: the paper's).
        users, buildings, obstacle_ratio, data_mbit, scheduler: as ``LawnEnv``'s.
        state: ``"maps"`` or an ego state (:data:`STATES`).
        frame: the heading frame (None: absolute for maps, target for the ego states).
        substitute: the substituting shield (``skytwin.env.substitute``).
        reward: a reward of :data:`REWARDS`.
        residual: must be None (not batched).
        max_episode_steps: the TimeLimit's steps (``make_vec`` passes the registration's).
        copy: return a copy of the observations (True, as ``SyncVectorEnv``); False
            returns the env's own array, rewritten by the next step.
        render_mode: must be None.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        shield: str = "twin",
        config: Config | None = None,
        users: int | None = None,
        buildings: int | None = None,
        obstacle_ratio: float | None = None,
        data_mbit: float | None = None,
        scheduler: str | None = None,
        state: str = "maps",
        frame: str | None = None,
        substitute: bool = False,
        reward: str = "paper",
        residual: str | None = None,
        max_episode_steps: int | None = None,
        copy: bool = True,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: the batched env does not render")
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs = {num_envs!r} must be a positive integer")
        self.width_rad = check_axes(state, frame, reward, residual)
        self.shield = check_shield(shield)
        self.cfg = scenario_config(config, users, buildings, obstacle_ratio, data_mbit, scheduler)
        self.num_envs, self.state, self.reward = num_envs, state, reward
        self.substitute = substitute
        self.max_episode_steps, self.copy, self.render_mode = max_episode_steps, copy, None
        self._world = BatchWorld(self.cfg, num_envs, shield)
        self._usable_j = usable_battery_j(self.cfg.uav)
        self._maps = BatchMaps(self.cfg, num_envs) if state == "maps" else None
        self._set_spaces()
        n = num_envs
        self._rngs = [seeding.np_random()[0] for _ in range(n)]
        self._autoreset = np.zeros(n, bool)
        self._return, self._stuck = np.zeros(n), np.zeros(n, dtype=np.int64)
        self._memory = np.tile(FRESH_MEMORY, (n, 1))
        self._subs = np.zeros((n, len(COUNT_KEYS)), dtype=np.int64)
        self._last = (np.full(n, -1), np.zeros(n), np.full(n, -1))
        self._ratio_range: tuple[float, float] | None = None

    def _set_spaces(self) -> None:
        if self._maps is not None:
            shape = (2, self.cfg.area.grid_m, self.cfg.area.grid_n)
        else:
            link, near, _ = EGO_PARTS[self.state]
            shape = (ego_dim(link, near),)
            self._ego = np.zeros((self.num_envs, *shape), dtype=np.float32)
        self.single_observation_space = spaces.Box(-1.0, 1.0, shape, np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    @property
    def mission_rngs(self) -> list[np.random.Generator]:
        """Each mission's own stream (its cities, schedules and fading; a checkpoint's)."""
        return self._rngs

    # resets --------------------------------------------------------------------------
    def reset(
        self, *, seed: int | list | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start missions on fresh cities (all, or ``options["reset_mask"]``)."""
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, bool)), dtype=bool)
        if mask.shape != (self.num_envs,) or not mask.any():
            raise ValueError(f"reset_mask must be {self.num_envs} bools, one True at least")
        self._ratio_range = options.pop("obstacle_ratio_range", None)
        seeds = self._seeds(seed)
        if isinstance(seed, int):
            super().reset(seed=seed)
        envs = np.flatnonzero(mask)
        for i in envs.tolist():
            if seeds[i] is not None:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
            self._start(i, options)
        self._autoreset[envs] = False
        return self._observe(envs), self._reset_info(mask)

    def _seeds(self, seed: int | list | None) -> list:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int):
            return [seed + i for i in range(self.num_envs)]
        if len(seed) != self.num_envs:
            raise ValueError(f"{len(seed)} seeds for {self.num_envs} envs")
        return list(seed)

    def _start(self, i: int, options: dict[str, Any]) -> None:
        """Mission i on a new scene (``LawnEnv.reset`` and the wrappers' resets)."""
        if self._ratio_range is not None and "scene" not in options:
            options = options | {"scene": mixed_scene(self.cfg, self._ratio_range, self._rngs[i])}
        scene, schedule = episode(self.cfg, self._rngs[i], options)
        self._world.load(i, scene, schedule)
        if self._maps is not None:
            self._maps.reset(i, self._world)
        self._return[i], self._stuck[i], self._subs[i] = 0.0, 0, 0
        self._memory[i] = FRESH_MEMORY
        self._last[0][i] = -1

    def _reset_info(self, mask: np.ndarray) -> dict[str, Any]:
        """The reset's info of the missions in ``mask`` (``LawnEnv.reset``'s keys)."""
        target = self._world.target_user()
        info: dict[str, Any] = {}
        _put(info, "served", np.zeros(self.num_envs, dtype=int), mask)
        _put(info, "averted", np.zeros(self.num_envs, bool), mask)
        _put(info, "crash", np.zeros(self.num_envs, bool), mask)
        _put(info, "target_user", target, mask)
        return info

    # the step ------------------------------------------------------------------------
    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One slot for every mission (an ended one is reset instead; module docstring)."""
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, 3):
            raise ValueError(f"actions must have shape ({self.num_envs}, 3), got {actions.shape}")
        resetting = self._autoreset.copy()
        active = ~resetting
        policy = actions.astype(np.float64)
        if not np.isfinite(policy[active]).all():
            raise ValueError("actions must be finite numbers in [-1, 1] (no NaN/inf)")
        env_actions, reasons = self._env_actions(policy, active)
        out = self._world.step(env_actions, active, self._rngs)
        terms = reward_terms(out, self._world.t, self.cfg)
        self._return[active] += terms["total"][active]
        terminated, truncated = self._ends(out, active)
        rewards = np.where(active, self._reward(out, terms), 0.0)
        self._remember(out, policy, active)
        info = self._step_info(out, terms, active, reasons)
        ended = active & (terminated | truncated)
        if ended.any():
            self._final_info(info, ended)
        for i in np.flatnonzero(resetting).tolist():
            self._start(i, {})
        if resetting.any():
            info = _merge(info, self._reset_info(resetting))
        self._autoreset = ended
        obs = self._observe(np.arange(self.num_envs))
        return obs, rewards, terminated, truncated, info

    def _env_actions(self, policy: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, Any]:
        """The frame's absolute actions, then the substituting shield's (float64 values)."""
        actions = policy
        if self.width_rad:
            actions = self._absolute(policy)
        if not self.substitute:
            return actions, None
        safe, reasons = substitute_actions(self._world, actions, active, MARGIN_M)
        return safe.astype(np.float64), reasons

    def _absolute(self, policy: np.ndarray) -> np.ndarray:
        """``frame.absolute_action`` for every mission, from its target's bearing."""
        world = self._world
        target = world.target_user()
        user = world.users_m[np.arange(self.num_envs), np.maximum(target, 0)]
        d = user[:, :2] - world.pos_m[:, :2]
        bearing = np.where(target >= 0, np.arctan2(d[:, 1], d[:, 0]), 0.0)
        a = np.clip(policy, -1.0, 1.0)
        psi = (bearing + self.width_rad * a[:, 2]) % (2.0 * np.pi)
        out = np.column_stack([a[:, 0], a[:, 1], psi / np.pi - 1.0]).astype(np.float32)
        return out.astype(np.float64)

    def _ends(self, out: Any, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(terminated, truncated) of the stepped missions (``LawnEnv.step``, TimeLimit)."""
        t = self._world.t
        lost = out.crash & (self.cfg.uav.on_crash == "end")
        terminated = active & (out.done | lost | self._out_of_energy())
        truncated = active & ~terminated & (t >= self.cfg.slot.max_slots)
        if self.max_episode_steps is not None:
            truncated |= active & (t >= self.max_episode_steps)
        return terminated, truncated

    def _out_of_energy(self) -> np.ndarray:
        """(N,) the battery (if any) has run out before the mission completed."""
        world, usable_j = self._world, self._usable_j
        if usable_j is None:
            return np.zeros(self.num_envs, bool)
        return (world.energy_j > usable_j) & ~world.served.all(axis=1)

    def _reward(self, out: Any, terms: dict[str, np.ndarray]) -> np.ndarray:
        """The reward the method trains on (the paper's, a progress reward, or r5 swapped)."""
        if self.reward == "paper":
            return terms["total"]
        if self.reward == APPROACH_FOR_R5:
            return paper_with_approach(out, terms, self.cfg)
        return progress_rewards(out, self._world.delivered_bit, self.cfg, WEIGHTS[self.reward])

    def _remember(self, out: Any, policy: np.ndarray, active: np.ndarray) -> None:
        """The ego state's memory and link entries of the slot just run."""
        envs = np.flatnonzero(active)
        blocked = out.averted | out.crash
        self._stuck[envs] = np.where(blocked[envs], self._stuck[envs] + 1, 0)
        memory_rows(blocked, self._stuck, policy, envs, self._memory)
        now = (out.served_user, out.rate_uk_bps, out.target_user)
        for kept, value in zip(self._last, now, strict=True):
            kept[envs] = value[envs]

    def _observe(self, envs: np.ndarray) -> np.ndarray:
        if self._maps is not None:
            obs = self._maps.update(self._world, envs)
        else:
            ego = EGO_PARTS[self.state]
            ego_states(self._world, envs, self._memory, self._ego, ego, self._last)
            obs = self._ego
        return obs.copy() if self.copy else obs

    # infos ---------------------------------------------------------------------------
    def _step_info(self, out: Any, terms: dict, active: np.ndarray, reasons) -> dict[str, Any]:
        """The stepped missions' info (``LawnEnv.step`` and the wrappers' keys)."""
        world, info = self._world, {}
        if not active.any():
            return info  # every mission resets this step
        info["reward_terms"] = {}
        for name, values in terms.items():
            _put(info["reward_terms"], name, values, active)
        info["_reward_terms"] = active.copy()
        _put(info, "served", world.served.sum(axis=1).astype(int), active)
        _put(info, "averted", out.averted, active)
        _put(info, "crash", out.crash, active)
        _put(info, "target_user", out.target_user, active)
        if self.cfg.uav.boundary == "clamp":
            _put(info, "clamps", world.clamped_total, active)
        if reasons is not None:
            self._count_substitutions(reasons, active)
            for c, key in enumerate(COUNT_KEYS):
                _put(info, key, self._subs[:, c], active)
        return info

    def _count_substitutions(self, reasons: np.ndarray, active: np.ndarray) -> None:
        """``SafeSubstitution``'s per-episode counts: all, boundary (1), obstacle (2)."""
        changed = active & (reasons > 0)
        self._subs[changed, 0] += 1
        self._subs[changed & (reasons == 1), 1] += 1
        self._subs[changed & (reasons == 2), 2] += 1

    def _final_info(self, info: dict[str, Any], ended: np.ndarray) -> None:
        """The episode metrics of the missions that ended (``LawnEnv.episode_metrics``)."""
        world = self._world
        completed = world.served.all(axis=1) & (world.crashes_total == 0)
        bits = np.minimum(world.delivered_bit, self.cfg.mission.data_mbit * 1e6).sum(axis=1)
        spent = world.energy_j > 0
        per_j = np.divide(bits, world.energy_j, out=np.full(self.num_envs, math.nan), where=spent)
        metrics = {
            "episode_return": self._return.copy(),
            "slots": world.t.astype(int),
            "mission_time_s": np.where(completed, world.t * self.cfg.slot.slot_s, math.nan),
            "gus_served": world.served.sum(axis=1).astype(int),
            "averted_collisions": world.averted_total.astype(int),
            "crashes": world.crashes_total.astype(int),
            "path_length_m": world.path_length_m.copy(),
            "energy_j": world.energy_j.copy(),
            "bits_per_j": per_j,
            "out_of_energy": self._out_of_energy(),
            "completed": completed,
        }
        assert tuple(metrics) == METRIC_NAMES
        info["episode_metrics"] = {}
        for name, values in metrics.items():
            _put(info, name, values, ended)
            _put(info["episode_metrics"], name, values, ended)
        info["_episode_metrics"] = ended.copy()


def _put(info: dict[str, Any], key: str, values: np.ndarray, mask: np.ndarray) -> None:
    """``info[key]`` = values where ``mask`` (zeros elsewhere) and ``info["_key"]`` = mask."""
    arr = np.zeros(len(mask), dtype=np.asarray(values).dtype)
    arr[mask] = np.asarray(values)[mask]
    info[key], info[f"_{key}"] = arr, np.asarray(mask, dtype=bool).copy()


def _merge(info: dict[str, Any], other: dict[str, Any]) -> dict[str, Any]:
    """Two vector infos of disjoint missions in one (``VectorEnv._add_info``'s result)."""
    for key, values in other.items():
        if key.startswith("_") or key not in info:
            info.setdefault(key, values)
            continue
        mask = other[f"_{key}"]
        info[key][mask] = values[mask]
        info[f"_{key}"] = info[f"_{key}"] | mask
    return info
