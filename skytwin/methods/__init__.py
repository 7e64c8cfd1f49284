"""The methods of the paper's comparison, our variants and the planners, by name.

A *method* is a way to fly (docs/design.md section 5): a learned agent (TD3 or DDPG)
with a shield mode, a scripted yardstick (a fixed action, no learning) or a classical
planner; it is a point on named axes (:class:`Method`), and :data:`METHODS` below is the
registry: every name, help text and list (``families``, ``paired``, ``tagged``,
``yardstick``, ``LEARNED``) is read from it. Every method flies through the same
:class:`skytwin.policy.Policy` interface, ``reset(env)`` then ``act(obs, env)`` each
slot, so evaluation and the mission command treat them alike.

Data and queries only, in two modules read through this package: ``registry.py`` (the
data: :class:`Method`, :data:`METHODS`, :data:`TAGS`) and ``queries.py`` (which methods:
:func:`select`, :func:`tagged`, :func:`paired`, :func:`families`, :func:`yardstick`):
every list of methods elsewhere is a query, never a list by hand.
:func:`skytwin.env.factory.make_env` builds a method's env and
:func:`skytwin.agents.policies.load_policy` its policy; the registry imports neither.

The paper's four are ``dt-td3``, ``td3``, ``dt-ddpg``, ``ddpg`` (its state, absolute
heading, cancelling shield, vetoed band). With DT the shield and the state use the twin
map (``twin``); without DT only the most recent sensing (``snapshot``). A learned
method's shipped policy is ``<models>/<name>.pt`` (:func:`models_dir`).

Our changes are axes: the egocentric state (``*-ego*``), target-relative heading frames,
the substituting shield (``*-safe``), the clamped band and mixed training densities.
"""

from skytwin.methods.queries import (
    families,
    get_method,
    paired,
    select,
    tagged,
    with_shield,
    yardstick,
)
from skytwin.methods.registry import (
    DEFAULT_MISSION_METHOD,
    ENV_AXES,
    FULL_AHEAD,
    LEARNED,
    METHODS,
    MODELS_DIR,
    ONE_CHANGES,
    RULES,
    SCRIPTED,
    TAGS,
    Method,
    MethodError,
)

__all__ = [
    "DEFAULT_MISSION_METHOD",
    "ENV_AXES",
    "FULL_AHEAD",
    "LEARNED",
    "METHODS",
    "MODELS_DIR",
    "ONE_CHANGES",
    "RULES",
    "SCRIPTED",
    "TAGS",
    "Method",
    "MethodError",
    "families",
    "get_method",
    "paired",
    "select",
    "tagged",
    "with_shield",
    "yardstick",
]
