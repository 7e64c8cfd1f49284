"""Frozen, typed, validated configuration with the paper's defaults (docs/design.md section 1).

Every field carries its unit in its name and an allowed range. Construction validates:
an out-of-range or non-finite value raises :class:`ConfigError` naming the field, the
bad value and the allowed range; loading a file with an unknown key raises too, never a
silent default.

Example:
    >>> cfg = Config()
    >>> cfg.uav.v_max_mps
    40.0
    >>> cfg2 = cfg.override({"mission.n_users": 12, "uav.v_max_mps": 30})
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skytwin.config.checks import ConfigError, Validated, ranged
from skytwin.config.sections import (
    BOUNDARY_MODES,
    FOOTPRINTS,
    FORMULA_MODELS,
    LOS_MODELS,
    ON_CRASH,
    RADIO_MODELS,
    SENSING_MODELS,
    AreaConfig,
    CityConfig,
    EnergyConfig,
    FleetConfig,
    MissionConfig,
    RadioConfig,
    RewardConfig,
    SchedulerConfig,
    SensingConfig,
    SlotConfig,
    TD3Config,
    UavConfig,
)

__all__ = [
    "BOUNDARY_MODES", "FOOTPRINTS", "FORMULA_MODELS", "LOS_MODELS", "ON_CRASH", "RADIO_MODELS",
    "SENSING_MODELS",
    "AreaConfig", "CityConfig",
    "Config", "ConfigError", "EnergyConfig", "FleetConfig", "MissionConfig", "RadioConfig",
    "RewardConfig", "SchedulerConfig", "SensingConfig", "SlotConfig", "TD3Config",
    "UavConfig", "Validated", "from_dict", "load_config", "parse_overrides", "ranged",
    "to_dict",
]  # fmt: skip


@dataclass(frozen=True)
class Config(Validated):
    """The whole configuration; every section has the paper's defaults."""

    area: AreaConfig = field(default_factory=AreaConfig)
    city: CityConfig = field(default_factory=CityConfig)
    uav: UavConfig = field(default_factory=UavConfig)
    slot: SlotConfig = field(default_factory=SlotConfig)
    radio: RadioConfig = field(default_factory=RadioConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    scheduler: SchedulerConfig = field(default_factory=SchedulerConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    td3: TD3Config = field(default_factory=TD3Config)
    fleet: FleetConfig = field(default_factory=FleetConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    energy: EnergyConfig = field(default_factory=EnergyConfig)

    def _check(self) -> None:
        x, y, z = self.uav.start_m
        if not (0 <= x <= self.area.size_x_m and 0 <= y <= self.area.size_y_m):
            raise ConfigError(f"uav.start_m = {self.uav.start_m} lies outside the area")
        if self.uav.z_max_m > self.area.height_m:
            raise ConfigError(
                f"uav.z_max_m = {self.uav.z_max_m} exceeds area.height_m = {self.area.height_m}"
            )
        last_x = x + (self.fleet.n_uavs - 1) * self.fleet.start_spacing_m
        if last_x > self.area.size_x_m:
            raise ConfigError(
                f"fleet: UAV {self.fleet.n_uavs - 1} would start at x = {last_x} m, outside the "
                f"area (fleet.n_uavs = {self.fleet.n_uavs}, start_spacing_m = "
                f"{self.fleet.start_spacing_m})"
            )

    def override(self, changes: Mapping[str, Any]) -> Config:
        """Return a copy with dotted keys replaced, e.g. ``{"uav.v_max_mps": 30}``."""
        tree = to_dict(self)
        for dotted, value in changes.items():
            node = tree
            *parents, leaf = dotted.split(".")
            for part in parents:
                if part not in node or not isinstance(node[part], dict):
                    sections = sorted(k for k, v in node.items() if isinstance(v, dict))
                    raise ConfigError(
                        f"unknown config section {part!r} in {dotted!r}; known: {sections}"
                    )
                node = node[part]
            if leaf not in node:
                raise ConfigError(f"unknown config key {dotted!r}; known: {sorted(node)}")
            node[leaf] = value
        return from_dict(tree)


def to_dict(cfg: Any) -> dict[str, Any]:
    """Nested plain dict of a config (tuples kept as lists for TOML/JSON)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = to_dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def _build(cls: type, data: Mapping[str, Any], where: str) -> Any:
    """Construct dataclass ``cls`` from ``data``, refusing unknown keys."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"config section {where or 'root'} must be a table, got {data!r}")
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(
            f"unknown config key(s) {unknown} in section {where or 'root'}; known: {sorted(known)}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        default = known[name].default_factory  # type: ignore[misc]
        if default is not dataclasses.MISSING and dataclasses.is_dataclass(default):
            kwargs[name] = _build(default, value, f"{where}.{name}".lstrip("."))
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def from_dict(data: Mapping[str, Any]) -> Config:
    """Build a validated Config from a nested mapping; missing keys take defaults."""
    return _build(Config, data, "")


def load_config(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> Config:
    """Load a TOML file (or defaults when path is None), then apply dotted overrides.

    Raises:
        ConfigError: the file is missing, unreadable or not TOML, or a value is invalid.
    """
    cfg = Config()
    if path is not None:
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        try:
            text = Path(path).read_text(encoding="utf-8")
            data = tomllib.loads(text)
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError(f"config file {str(path)!r}: cannot read it ({err})") from err
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"config file {str(path)!r} is not valid TOML: {err}") from err
        cfg = from_dict(data)
    return cfg.override(overrides) if overrides else cfg


def parse_overrides(items: Sequence[str] | None) -> dict[str, Any]:
    """``["uav.v_max_mps=30", "uav.boundary=clamp"]`` -> dotted overrides.

    A value is read as a TOML value (``30``, ``0.5``, ``true``, ``[10, 10, 20]``,
    ``"text"``); anything else is kept as a string. The keys and values are validated
    when the overrides are applied (:meth:`Config.override`).

    Raises:
        ConfigError: an item without ``=`` or with an empty key.
    """
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {item!r}: expected section.field=value")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        out[key.strip()] = value
    return out
