"""The command-line options every scenario-building command shares, defined once.

A command declares ``suite: str = SUITE``, ``config: str = CONFIG``, ``sets: list[str] =
SETS`` (and the scenario shorthands it takes) and turns them into one config with
:func:`config_from`; bad input leaves through :func:`fail` (exit code 2, one line).
The checks more than one command group makes (a method name, a scenario file) are here
too, so that the command modules (``cli_*.py``) share them without importing ``cli.py``.
"""

from __future__ import annotations

import typer


def help_text(kinds: tuple[str, ...] = ("learned", "scripted", "planner")) -> str:
    """The registry's methods of ``kinds`` by name, for the command line's help."""
    from skytwin.methods import METHODS

    return ", ".join(name for name, m in METHODS.items() if m.kind in kinds)


def fail(message: str) -> None:
    """Print a clear error and exit with code 2 (bad input), no traceback."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=2)


CONFIG = typer.Option(None, help="TOML config file (default: the paper's values)")
SETS = typer.Option(
    None, "--set", help="override one config value, section.field=value (repeatable)"
)
SUITE = typer.Option(
    None, help="scenario suite (skytwin suites): paper, heavy, regulated, regulated-heavy, ..."
)
SUITE_GU_DRAWS = "0:20"
"""GU draws a suite on a shipped scene flies by default (``evaluate --suite``)."""
SCENES = typer.Option(
    None, "--scenes", help="fly scenario files instead: files, folders or shipped names"
)
UAVS = typer.Option(None, help="fleet size N (fleet.n_uavs; default 1): N UAVs sharing one twin")
SHIELD = typer.Option(
    None, help="fly with this shield mode instead of the method's: twin, snapshot, strict"
)
USERS = typer.Option(None, help="GUs K (default 10)")
BUILDINGS = typer.Option(None, help="number of buildings (default 8)")
OBSTACLE_RATIO = typer.Option(None, help="building volume ratio instead")
DATA_MBIT = typer.Option(None, help="data per GU [Mbit] (default 10)")


def config_from(path: str | None, sets: list[str] | None, suite: str | None = None):
    """The scenario config of ``--suite`` or ``--config``, then ``--set``, or exit 2."""
    from skytwin.config import ConfigError, load_config, parse_overrides
    from skytwin.suites import SuiteError, suite_config

    if suite and path:
        fail(f"--suite {suite!r} and --config {path!r}: give one (--set applies on top of either)")
    try:
        if suite:
            return suite_config(suite, parse_overrides(sets))
        return load_config(path, parse_overrides(sets))
    except (ConfigError, SuiteError) as err:
        fail(str(err))


def suite_scene(suite: str | None) -> str | None:
    """The shipped scene a suite flies (None: generated cities, or no suite)."""
    from skytwin.suites import load_suite

    return load_suite(suite).scene if suite else None


def with_uavs(cfg, uavs: int | None):
    """``cfg`` with ``fleet.n_uavs = uavs`` (None: as it is), or exit 2."""
    from skytwin.config import ConfigError

    if uavs is None:
        return cfg
    try:
        return cfg.override({"fleet.n_uavs": uavs})
    except ConfigError as err:
        fail(f"--uavs {uavs}: {err}")


def _method_or_fail(name: str, policy: str | None = None):
    """The registry entry ``name`` (exit 2 if unknown; ``policy`` only for learned ones)."""
    from skytwin.methods import MethodError, get_method

    try:
        m = get_method(name)
    except MethodError as err:
        fail(str(err))
    if policy is not None and not m.learned:
        fail(f"--policy {policy!r}: {name!r} is a {m.kind} method and flies no policy file")
    return m


def _scene_file(name: str | None, cfg=None):
    """The scenario file ``name`` (a path or a shipped scene), or exit 2; None: None."""
    from skytwin.scenes.file import SceneFileError, load_scene_file

    if name is None:
        return None
    try:
        return load_scene_file(name, cfg)
    except SceneFileError as err:
        fail(str(err))
