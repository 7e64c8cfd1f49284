"""Queries on the registry: every list of methods is one of these, never a list by hand.

What: the names of the methods that match axes and tags (:func:`select`), a method's
yardstick, the pairs that differ on one axis (the paper's claims), the env families (the
row order of the tables), a method under another shield, and lookup by name with a clear
error. Why apart from the data: the registry (``registry.py``) says what a method is,
these say which methods a table, figure or command shows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from skytwin.methods.registry import ENV_AXES, METHODS, TAGS, Method, MethodError
from skytwin.twin.shield import SHIELD_MODES


def select(
    kind: str | None = None,
    tags: tuple[str, ...] = (),
    without: tuple[str, ...] = (),
    where: Callable[[Method], bool] | None = None,
    **axes: object,
) -> tuple[str, ...]:
    """The names of the methods that match, in registry order.

    Args:
        kind: ``"learned"``, ``"planner"`` or ``"scripted"`` (None: any).
        tags: a method must carry every one of them (:data:`TAGS`).
        without: a method must carry none of them.
        where: a further test on the entry (for what no axis value says, such as "has a rule").
        **axes: values of :class:`Method` fields that must match exactly.

    Raises:
        MethodError: an unknown tag or axis; the message names it and the known ones.
    """
    unknown = sorted((set(tags) | set(without)) - set(TAGS))
    if unknown:
        raise MethodError(f"tags {unknown}; allowed: {', '.join(TAGS)}")
    fields = {f.name for f in dataclasses.fields(Method)}
    if bad := sorted(set(axes) - fields):
        raise MethodError(f"axes {bad}; allowed: {', '.join(sorted(fields))}")
    return tuple(
        name
        for name, m in METHODS.items()
        if (kind is None or m.kind == kind)
        and all(t in m.tags for t in tags)
        and not any(t in m.tags for t in without)
        and all(getattr(m, a) == v for a, v in axes.items())
        and (where is None or where(m))
    )


def yardstick(method: Method) -> Method | None:
    """The fixed-action scripted method of the same env (state, frame, shield rule, band).

    The scripted methods fly in ``twin`` mode; a fixed action reads no state, so the
    mode changes only what its shield knows. A rule (``scripted-ego-glide``) is a
    baseline, not a yardstick. None when the env has no fixed-action method.
    """
    for m in METHODS.values():
        same_env = all(getattr(m, a) == getattr(method, a) for a in ENV_AXES)
        if m.kind == "scripted" and m.rule is None and same_env:
            return m
    return None


def _other_axes(method: Method, axis: str) -> tuple:
    """The method's values on every axis but ``axis`` (its name, help text and tags aside)."""
    skip = {"name", "description", "tags", axis}
    return tuple(getattr(method, f.name) for f in dataclasses.fields(Method) if f.name not in skip)


def paired(axis: str, better: str, worse: str) -> list[tuple[str, str]]:
    """(better, worse) learned methods that differ only on ``axis``, in registry order.

    The paper's orderings are ``paired("shield", "twin", "snapshot")`` (DT beats no DT)
    and ``paired("algo", "td3", "ddpg")`` (TD3 beats DDPG).
    """
    learned = [m for m in METHODS.values() if m.learned]
    return [
        (a.name, b.name)
        for a in learned
        for b in learned
        if getattr(a, axis) == better
        and getattr(b, axis) == worse
        and _other_axes(a, axis) == _other_axes(b, axis)
    ]


def families() -> list[list[str]]:
    """The methods grouped by env (:data:`ENV_AXES`), planners last.

    Within a group the learned methods come first, then their yardstick: the row order
    of every results table.
    """
    groups: dict[tuple, list[str]] = {}
    for m in METHODS.values():
        key = ("planner",) if m.kind == "planner" else tuple(getattr(m, a) for a in ENV_AXES)
        groups.setdefault(key, []).append(m.name)
    for members in groups.values():
        members.sort(key=lambda n: METHODS[n].kind == "scripted")
    planners = groups.pop(("planner",))
    return [*groups.values(), planners]


def with_shield(method: Method, shield: str | None) -> Method:
    """``method`` flown with shield mode ``shield`` (None: its own), for a study.

    Raises:
        MethodError: an unknown mode, or a planner (it plans on its own map).
    """
    if shield is None or shield == method.shield:
        return method
    if shield not in SHIELD_MODES:
        raise MethodError(f"--shield {shield!r}; allowed: {', '.join(SHIELD_MODES)}")
    if method.kind == "planner":
        raise MethodError(f"--shield applies to learned and scripted methods, not {method.name!r}")
    return dataclasses.replace(method, shield=shield)


def tagged(tag: str) -> list[str]:
    """The names of the methods tagged ``tag`` (:data:`TAGS`), in registry order.

    Raises:
        MethodError: an unknown tag; the message names it and the known ones.
    """
    if tag not in TAGS:
        raise MethodError(f"--tag {tag!r}; allowed: {', '.join(TAGS)}")
    return [name for name, m in METHODS.items() if tag in m.tags]


def get_method(name: str) -> Method:
    """The registry entry for ``name``.

    Raises:
        MethodError: for an unknown name; the message lists the known ones.
    """
    if name not in METHODS:
        import difflib

        close = difflib.get_close_matches(name, list(METHODS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise MethodError(f"unknown method {name!r}{hint} (known: {', '.join(METHODS)})")
    return METHODS[name]
