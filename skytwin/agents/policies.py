"""The policy that flies a method: a trained agent, a scripted rule or action, a planner.

:func:`load_policy` turns a :class:`skytwin.methods.Method` into a
:class:`skytwin.policy.Policy`: a learned method's policy file (:func:`load_agent_policy`,
checked against the method it records, the area it was trained on and its dynamics), a
scripted method's fixed action (:class:`ConstantPolicy`) or rule (:func:`rule_policy`),
or a planner (``skytwin.planning.make_planner``). :func:`teacher_policy` is what a
taught method's first training steps fly.

It lives here, not in :mod:`skytwin.methods`, so that the registry stays data and
queries. It reads the registry; the registry never imports it. torch, the networks and
the planners are imported where they are used.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.methods import RULES, Method, MethodError
from skytwin.policy import Policy


def rule_policy(name: str) -> Policy:
    """The policy of rule ``name`` (:mod:`skytwin.planning.glide`).

    ``glide`` is :class:`~skytwin.planning.glide.GlidePolicy`, ``glide-safe``
    :class:`~skytwin.planning.glide.SafeGlidePolicy`.
    """
    if name not in RULES:
        raise MethodError(f"rule {name!r}; allowed: {', '.join(RULES)}")
    from skytwin.planning.glide import GlidePolicy, SafeGlidePolicy

    return SafeGlidePolicy() if name == "glide-safe" else GlidePolicy()


def teacher_policy(method: Method) -> Policy | None:
    """What a learned method's first ``td3.learning_starts`` steps fly (plus noise).

    Its teacher rule; for a residual method a zero correction (its base rule itself,
    so that the behaviour cloning that follows starts the actor at 0); else None (the
    paper's uniform random actions).
    """
    if not method.taught:
        return None
    return rule_policy(method.teacher) if method.teacher else ConstantPolicy((0.0, 0.0, 0.0))


def load_policy(method: Method, cfg: Config, path: str | Path | None = None) -> Policy:
    """The policy that flies ``method``: a trained agent or a planner.

    Args:
        method: the registry entry.
        cfg: the scenario config (planners read it).
        path: policy file for a learned method; default ``models/<name>.pt``.

    Raises:
        MethodError: the policy file is missing or unusable, records another method,
            the planners are absent, or the scenario's area is not the one the policy
            was trained on.
    """
    if method.kind == "scripted":
        return rule_policy(method.rule) if method.rule else ConstantPolicy(method.action)
    if not method.learned:
        return _make_planner(method, cfg)
    path = Path(path) if path else method.default_policy_path
    if path == method.default_policy_path and not path.exists():
        raise MethodError(
            f"method {method.name!r} has no shipped policy ({path.name} is not in models/): "
            f"train one with skytwin train --method {method.name}, or give --policy"
        )
    policy = load_agent_policy(path)
    check_recorded_method(method, policy.meta, path)
    check_trained_area(method, policy.meta, cfg)
    changed = dynamics_changes(policy.meta, cfg)
    if changed:
        import warnings

        warnings.warn(
            f"method {method.name!r} was trained with other dynamics ({', '.join(changed)}); "
            "it flies, but its actions were learned for the trained values",
            UserWarning,
            stacklevel=2,
        )
    return policy


def check_recorded_method(method: Method, meta: dict, path: str | Path) -> None:
    """A policy file flies only as the method it records (``meta["method"]``).

    Another method's file would fly under the wrong name (its state, frame or shield
    may even match, so nothing else would stop it) and the result would be labelled
    with a method that was never trained. A file that records no method (written by
    ``save_policy`` outside a training run) is taken as given.

    Raises:
        MethodError: naming the file, both methods and the method to fly it with.
    """
    recorded = meta.get("method")
    if recorded is None or recorded == method.name:
        return
    raise MethodError(
        f"policy file {str(path)!r} records method {recorded!r}, not {method.name!r}: fly "
        f"it with --method {recorded}, or give a policy file of {method.name!r}"
    )


AREA_FIELDS = ("size_x_m", "size_y_m", "height_m", "grid_m", "grid_n")


def check_trained_area(method: Method, meta: dict, cfg: Config) -> None:
    """A learned policy flies only the area and grid it was trained on.

    Its state (maps on the grid, positions scaled by the area) would mean something
    else on another area; the planners fly any area.

    Raises:
        MethodError: naming both areas and what to do instead.
    """
    trained = (meta.get("config") or {}).get("area") or dataclasses.asdict(Config().area)
    now = dataclasses.asdict(cfg.area)
    if all(float(trained[k]) == float(now[k]) for k in AREA_FIELDS):
        return

    def text(a: dict) -> str:
        return (
            f"{a['size_x_m']:g} x {a['size_y_m']:g} x {a['height_m']:g} m on a "
            f"{a['grid_m']:g} x {a['grid_n']:g} grid"
        )

    raise MethodError(
        f"method {method.name!r} was trained on a {text(trained)}; this scenario's area is "
        f"{text(now)}, where its state would mean something else. Fly a planner, or import "
        f"a window of the trained size (skytwin scene import-geojson --size)"
    )


DYNAMICS_FIELDS = (
    ("uav", "v_max_mps"), ("uav", "z_min_m"), ("uav", "z_max_m"),
    ("slot", "delta1_s"), ("slot", "delta2_s"), ("slot", "delta3_s"),
)  # fmt: skip
"""What a learned policy's actions depend on beyond the area: speed, band and slot."""


def dynamics_changes(meta: dict, cfg: Config) -> list[str]:
    """``section.field trained -> now`` for each dynamics value that differs."""
    trained = meta.get("config") or {}
    out = []
    for section, field in DYNAMICS_FIELDS:
        was = (trained.get(section) or {}).get(field)
        now = getattr(getattr(cfg, section), field)
        if was is not None and float(was) != float(now):
            out.append(f"{section}.{field} {float(was):g} -> {float(now):g}")
    return out


def _make_planner(method: Method, cfg: Config) -> Policy:
    try:
        from skytwin.planning import make_planner
    except ImportError as exc:
        raise MethodError(f"method {method.name!r} needs skytwin.planning: {exc}") from exc
    return make_planner(method.planner, cfg)


class ConstantPolicy:
    """The same action every slot: a policy that learns nothing (the ``scripted`` methods).

    Args:
        action: (3,) action in [-1, 1], in the frame of the env it flies.
    """

    def __init__(self, action: tuple[float, float, float]) -> None:
        self.action = np.asarray(action, dtype=np.float32)

    def reset(self, env: Any) -> None:
        """Nothing to reset."""

    def act(self, obs: np.ndarray, env: Any = None) -> np.ndarray:
        """The fixed action, whatever the observation."""
        return self.action.copy()


class AgentPolicy:
    """A trained actor as a :class:`Policy`: deterministic actions pi(s), no noise.

    Args:
        stem: the parameter-free input preprocessing (pooling or identity).
        actor: the actor network (stem(observations) -> actions (B, A) in [-1, 1]).
        obs_shape: the observation shape it was trained on.
        meta: what the policy file says about its training.
    """

    def __init__(self, stem: Any, actor: Any, obs_shape: tuple[int, ...], meta: dict) -> None:
        self.stem, self.actor = stem, actor
        self.obs_shape = tuple(obs_shape)
        self.meta = meta

    def reset(self, env: Any) -> None:
        """Nothing to reset: the policy is memoryless."""

    def act(self, obs: np.ndarray, env: Any = None) -> np.ndarray:
        """(A,) float32 action in [-1, 1] for one observation of ``obs_shape``."""
        import torch

        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape != self.obs_shape:
            raise MethodError(f"observation shape {obs.shape} != policy's {self.obs_shape}")
        with torch.inference_mode():  # the networks have no train/eval-dependent layers
            action = self.actor(self.stem(torch.from_numpy(obs)[None]))[0]
        return action.numpy().astype(np.float32)


def load_agent_policy(path: str | Path) -> AgentPolicy:
    """Rebuild the deterministic policy of a file written by ``skytwin.agents.save_policy``.

    Raises:
        MethodError: the file is missing, corrupt or not a policy file.
    """
    import torch
    from gymnasium import spaces

    from skytwin.agents.checkpoint import POLICY_KIND, CheckpointError, load_checkpoint
    from skytwin.agents.networks import make_networks

    try:
        state = load_checkpoint(path, required=("kind", "actor", "preset", "obs_shape"))
    except CheckpointError as err:
        raise MethodError(f"policy file {str(path)!r}: {err.problem}") from err
    if state["kind"] != POLICY_KIND:
        raise MethodError(f"policy file {str(path)!r} holds {state['kind']!r}, not a policy")
    obs_space = spaces.Box(-1.0, 1.0, tuple(state["obs_shape"]), np.float32)
    act_space = spaces.Box(-1.0, 1.0, (int(state["action_dim"]),), np.float32)
    with torch.random.fork_rng(devices=[]):
        nets = make_networks(state["preset"], obs_space, act_space, n_critics=1)
    try:
        nets.actor.load_state_dict(state["actor"])
    except RuntimeError as err:
        raise MethodError(
            f"policy file {str(path)!r} does not fit the current {state['preset']!r} networks "
            f"(trained with another version of the preset?): {str(err)[:160]}"
        ) from err
    return AgentPolicy(nets.stem, nets.actor.eval(), obs_space.shape, state.get("meta", {}))
