"""The env a method flies: ``skytwin/Lawn-v0`` wrapped on the method's axes.

:func:`make_env` builds one mission of a :class:`skytwin.methods.Method` (its shield
mode, its config's band and footprint, then the wrapper chain of our changes: the
substituting shield, the ego state or a target frame, the veto flag, the progress
reward, the residual rule); :func:`make_vec_env` builds N missions stepped together on
the same axes (:class:`skytwin.env.vector.LawnVectorEnv`).

It lives here, not in :mod:`skytwin.methods`, so that the registry stays data and
queries (no gymnasium env, no wrappers) and the env package owns how its wrappers are
chained. It reads the registry; the registry never imports it. The wrappers are
imported where they are used, so a method pays only for the wrappers it flies.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from skytwin.config import Config
from skytwin.methods import Method


def make_env(method: Method, cfg: Config, **kwargs: Any) -> Any:
    """A ``skytwin/Lawn-v0`` env in the method's shield mode, on config ``cfg``."""
    cfg = method.config(cfg)
    env = gymnasium.make("skytwin/Lawn-v0", shield=method.shield, config=cfg, **kwargs)
    if method.substitute:
        from skytwin.env.substitute import SafeSubstitution

        env = SafeSubstitution(env, cfg, method.shield)
    if method.state in EGO_STATES:
        from skytwin.env.ego_state import EgoWrapper

        link, near = method.state != "ego", method.state in ("ego-near", "ego-seen")
        seen = method.state == "ego-seen"
        env = EgoWrapper(env, link=link, near=near, seen=seen)  # and the target frame
    elif method.frame != "absolute":
        from skytwin.env.frame import TargetFrame

        env = TargetFrame(env, method.frame)
    if method.state == "maps-veto":
        from skytwin.env.veto_flag import VetoInState

        env = VetoInState(env)
    if method.reward != "paper":
        from skytwin.env.progress_reward import reward_wrapper

        env = reward_wrapper(env, method.reward)
    if method.residual:
        from skytwin.agents.policies import rule_policy
        from skytwin.env.residual import ResidualRule

        env = ResidualRule(env, rule_policy(method.residual))
    return env


EGO_STATES = ("ego", "ego-link", "ego-near", "ego-seen")
"""The egocentric vector states (:mod:`skytwin.env.ego_state`)."""


def make_vec_env(method: Method, cfg: Config, num_envs: int, **kwargs: Any) -> Any:
    """``num_envs`` missions of ``make_env(method, cfg)`` stepped together.

    The vector entry point of ``skytwin/Lawn-v0`` (:class:`skytwin.env.vector.LawnVectorEnv`)
    on the method's axes; ``kwargs`` go to it (``copy``, ``max_episode_steps``, ...).

    Raises:
        ValueError: for an axis the batched env does not cover yet (the message names it).
    """
    return gymnasium.make_vec(
        "skytwin/Lawn-v0",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        shield=method.shield,
        config=method.config(cfg),
        state=method.state,
        frame=method.frame,
        substitute=method.substitute,
        reward=method.reward,
        residual=method.residual,
        **kwargs,
    )
