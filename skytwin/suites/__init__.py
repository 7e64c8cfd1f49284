"""Named scenario suites: a shipped config plus its own seed splits (docs/design.md section 10).

A suite is ``skytwin/suites/<name>.toml``: a ``[suite]`` table (``description``, the
``sources`` of its numbers, optionally a shipped ``scene`` it flies instead of
generated cities, optionally the ``itu`` preset its city generator is set to) and a
``[config]`` table with the config values that differ from the
paper's defaults. ``mission.seed_block`` gives each suite its own held-out, mission and
validation cities (``skytwin.seeds``). ``paper`` is the defaults, bit for bit.

Every command that builds a scenario takes ``--suite NAME``; ``--set`` applies on top.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skytwin.config import Config, ConfigError, from_dict
from skytwin.paths import SUITES_DIR

DEFAULT_SUITE = "paper"
_FOLDER = SUITES_DIR


class SuiteError(ValueError):
    """An unknown suite name or a suite file that does not load."""


@dataclass(frozen=True)
class Suite:
    """One named scenario suite.

    Attributes:
        name: the suite's name (its file's stem).
        description: one line for listings.
        sources: where each of its numbers comes from.
        config: the validated config of the suite.
        scene: a shipped scenario file the suite flies (GU draws over it), else None.
        itu: the ITU-R P.1410 preset the suite's cities are built to (``alpha``,
            ``beta_per_km2``, ``gamma_m``), else None.
    """

    name: str
    description: str
    sources: tuple[str, ...]
    config: Config
    scene: str | None = None
    itu: dict[str, float] | None = None


def suite_names() -> tuple[str, ...]:
    """Every shipped suite, ``paper`` first, the rest by name."""
    names = sorted(p.stem for p in _FOLDER.glob("*.toml"))
    return (DEFAULT_SUITE, *(n for n in names if n != DEFAULT_SUITE))


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    return tomllib.loads(path.read_text(encoding="utf-8"))


def load_suite(name: str) -> Suite:
    """The suite ``name``.

    Raises:
        SuiteError: an unknown name (the message lists the known ones and the closest),
            or a suite file whose config does not validate.
    """
    path = _FOLDER / f"{name}.toml"
    if not path.is_file():
        import difflib

        close = difflib.get_close_matches(name, suite_names(), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SuiteError(f"unknown suite {name!r}{hint}; known: {', '.join(suite_names())}")
    data = _read_toml(path)
    meta = data.get("suite", {})
    try:
        cfg = from_dict(data.get("config", {}))
    except ConfigError as err:
        raise SuiteError(f"suite {name!r} ({path}): {err}") from err
    sources = tuple(meta.get("sources", ()))
    itu = meta.get("itu")
    return Suite(name, str(meta.get("description", "")), sources, cfg, meta.get("scene"), itu)


def suite_config(name: str | None, overrides: dict[str, Any] | None = None) -> Config:
    """The config of suite ``name`` (None: the paper's defaults) with dotted ``overrides``.

    Raises:
        SuiteError: see :func:`load_suite`.
        ConfigError: an override is unknown or out of range.
    """
    cfg = load_suite(name).config if name else Config()
    return cfg.override(overrides) if overrides else cfg
