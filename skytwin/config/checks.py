"""The checks every config section runs on construction (:class:`Validated`).

What: a field declared with :func:`ranged` carries its allowed range; constructing a
section validates every such field (finite, inside its range, an integer where the field
is one, a list of the default's length for a list field) and the plain ones (true/false,
text), then the section's own cross-field ``_check``. Each refusal is a
:class:`ConfigError` naming the field, the bad value and what is allowed. Why apart: the
training run's config (``skytwin.learning.loop.RunConfig``) validates the same way.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import field
from typing import Any

INF = math.inf


class ConfigError(ValueError):
    """A configuration value is missing, unknown or outside its allowed range."""


def ranged(default: Any, lo: float = -INF, hi: float = INF, *, lo_open: bool = False) -> Any:
    """A dataclass field with an allowed closed range [lo, hi] (or (lo, hi] if lo_open)."""
    return field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": lo_open})


def _range_text(lo: float, hi: float, lo_open: bool) -> str:
    left = "(" if lo_open else "["
    return f"{left}{lo}, {hi}]"


def _check_number(owner: str, name: str, value: Any, meta: Mapping[str, Any]) -> None:
    """Raise ConfigError unless value is a finite number inside the field's range."""
    lo, hi, lo_open = meta["lo"], meta["hi"], meta["lo_open"]
    allowed = _range_text(lo, hi, lo_open)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}.{name} = {value!r} is not a number; allowed {allowed}")
    if not math.isfinite(value):
        raise ConfigError(f"{owner}.{name} = {value!r} is not finite; allowed {allowed}")
    too_low = value <= lo if lo_open else value < lo
    if too_low or value > hi:
        raise ConfigError(f"{owner}.{name} = {value!r} is out of range; allowed {allowed}")


def _check_plain(owner: str, name: str, kind: Any, value: Any) -> None:
    """A boolean or text field holds a value of its type."""
    if kind == "bool" and not isinstance(value, bool):
        raise ConfigError(f"{owner}.{name} = {value!r} must be true or false")
    if kind == "str" and not isinstance(value, str):
        raise ConfigError(f"{owner}.{name} = {value!r} must be text")


def _check_shape(owner: str, f: dataclasses.Field, value: Any) -> None:
    """A list for a list field (of its default's length), a single value otherwise."""
    wants_list = str(f.type).startswith("tuple")
    if wants_list and not isinstance(value, tuple):
        n = len(f.default) if isinstance(f.default, tuple) else "several"
        raise ConfigError(f"{owner}.{f.name} = {value!r} must be a list of {n} numbers")
    if wants_list and isinstance(f.default, tuple) and len(value) != len(f.default):
        raise ConfigError(
            f"{owner}.{f.name} = {list(value)!r} must be a list of {len(f.default)} numbers"
        )
    if not wants_list and isinstance(value, tuple):
        raise ConfigError(f"{owner}.{f.name} = {list(value)!r} must be one number, not a list")


class Validated:
    """Mixin: validate every ranged numeric field (scalars and tuples) after init."""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if "lo" not in f.metadata:
                _check_plain(owner, f.name, f.type, getattr(self, f.name))
                continue
            value = getattr(self, f.name)
            if value is None:
                continue
            _check_shape(owner, f, value)
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                _check_number(owner, f.name, v, f.metadata)
                if f.type == "int" and not isinstance(v, int):
                    raise ConfigError(f"{owner}.{f.name} = {v!r} must be an integer")
        self._check()

    def _check(self) -> None:
        """Cross-field checks; override in subclasses."""
