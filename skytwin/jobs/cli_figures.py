"""``skytwin figure`` and ``skytwin reproduce``: the paper's figures.

Commands of the ``skytwin`` command line (:mod:`skytwin.jobs.cli` registers them on its
app) over the figure registry (:mod:`skytwin.experiments.registry`), apart from
``cli.py`` so that each command group is one module.
"""

from __future__ import annotations

from pathlib import Path

import typer

from skytwin.jobs.options import (
    CONFIG,
    SETS,
    SUITE,
    _method_or_fail,
    _scene_file,
    config_from,
    fail,
)
from skytwin.methods import DEFAULT_MISSION_METHOD


def _out_dir(path: str | None, option: str = "--out"):
    """Create output folder ``path`` now (None: nothing to check), or exit 2."""
    from skytwin.outputs import OutputPathError, prepare_dir

    if path is None:
        return None
    try:
        return prepare_dir(path, option)
    except OutputPathError as err:
        fail(str(err))


def _experiments():
    """The figure registry (``skytwin.experiments``)."""
    from skytwin.experiments import registry

    return registry


def _budget(
    scenarios,
    points,
    backend,
    workers,
    address,
    models=None,
    logs=None,
    methods=None,
    showcase=None,
):
    from skytwin.experiments.common import TRAIN_DIR, Budget, policies_in

    chosen = tuple(m.strip() for m in methods.split(",")) if methods else None
    for name in (*(chosen or ()), *([showcase] if showcase else [])):
        _method_or_fail(name)
    try:
        return Budget(
            scenarios,
            points,
            methods=chosen,
            backend=backend,
            workers=workers,
            address=address,
            policies=policies_in(models),
            train_dir=logs or TRAIN_DIR,
            **({"showcase": showcase} if showcase else {}),
        )
    except ValueError as err:
        fail(str(err))


def _figure_help() -> str:
    from skytwin.experiments.registry import FIGURES

    return ", ".join(FIGURES) + " (a fig_ prefix is fine)"


_FIGURE_HELP = _figure_help()


def figure(
    name: str = typer.Argument(..., help=_FIGURE_HELP),
    out: str = typer.Option(
        None, help="output folder (default results/reproduce; results/figures: the committed)"
    ),
    scenarios: int = typer.Option(50, min=1, help="held-out scenarios per sweep point"),
    points: int = typer.Option(None, min=1, help="sweep points (default: the whole grid)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    workers: int = typer.Option(None, min=1, help="processes / local Ray CPUs (default: all)"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
    models: str = typer.Option(None, help="folder of <method>.pt (default: models/)"),
    logs: str = typer.Option(None, help="folder of training logs <method>.csv (results/train)"),
    methods: str = typer.Option(None, help="comma-separated methods the sweeps fly"),
    showcase: str = typer.Option(
        DEFAULT_MISSION_METHOD, help="method the state and trajectory figures fly"
    ),
    scene: str = typer.Option(None, help="trajectory: fly this scenario file instead"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Rebuild one figure of the paper's section V from the shipped logs and policies."""
    cfg = config_from(config, sets, suite)
    scene_file = _scene_file(scene, cfg)
    _out_dir(out)
    registry = _experiments()
    try:
        key = registry.canonical(name)
    except KeyError as err:
        fail(str(err.args[0]))
    if scene_file is not None and key != "trajectory":
        fail(f"--scene flies the trajectory figure only, not {key}")
    budget = _budget(scenarios, points, backend, workers, address, models, logs, methods, showcase)
    if scene_file is not None:
        import dataclasses

        budget = dataclasses.replace(budget, scene=scene_file.path)
    made = _guard(registry.make_figure, key, cfg, out=out, budget=budget)
    typer.echo(f"{key}: wrote {Path(made['png']).resolve()} and its CSV in {made['seconds']:.0f} s")


def _guard(fn, *args, **kwargs):
    """Run an experiment call; bad or missing data is a clear error, exit code 2.

    A missing policy or log, or data that do not fit together (a run's scenarios that
    are not the oracle's).
    """
    from skytwin.methods import MethodError

    try:
        return fn(*args, **kwargs)
    except (MethodError, FileNotFoundError, RuntimeError, ValueError) as err:
        fail(str(err))


def reproduce(
    retrain: bool = typer.Option(False, help="train the four methods first (hours)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
    workers: int = typer.Option(None, min=1, help="processes / local Ray CPUs (default: all)"),
    out: str = typer.Option(
        None, help="output folder (default results/reproduce; results/figures: the committed)"
    ),
    scenarios: int = typer.Option(50, min=1, help="held-out scenarios per sweep point"),
    points: int = typer.Option(None, min=1, help="sweep points (default: what fits --minutes)"),
    minutes: float = typer.Option(25.0, min=1.0, help="wall time the sweep points are planned for"),
    steps: int = typer.Option(None, min=1, help="with --retrain: env steps per method"),
    only: str = typer.Option(None, help="comma-separated figure names (default: all)"),
    models: str = typer.Option(None, help="folder of <method>.pt (default: models/)"),
    logs: str = typer.Option(None, help="folder of training logs <method>.csv (results/train)"),
    methods: str = typer.Option(None, help="comma-separated methods the sweeps fly"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Rebuild every figure of the paper (from the shipped models, or --retrain)."""
    import time

    cfg = config_from(config, sets, suite)
    _out_dir(out)
    registry = _experiments()
    names = [n.strip() for n in only.split(",")] if only else list(registry.FIGURES)
    try:
        names = [registry.canonical(n) for n in names]
    except KeyError as err:
        fail(str(err.args[0]))
    budget = _budget(scenarios, points, backend, workers, address, models, logs, methods)
    start = time.perf_counter()
    made = _guard(
        registry.reproduce,
        names,
        out,
        budget,
        retrain=retrain,
        steps=steps,
        echo=typer.echo,
        cfg=cfg,
        minutes=minutes,
    )
    drawn = [m for m in made if "skipped" not in m]
    folder = registry.out_dir(out).resolve()
    typer.echo(
        f"reproduce: {len(drawn)} figures in {time.perf_counter() - start:.0f} s, written to "
        f"{folder}"
    )
    skipped = [m["name"] for m in made if "skipped" in m]
    if skipped:
        typer.echo(f"reproduce: skipped for lack of repository data: {', '.join(skipped)}")
    if not drawn:
        fail("reproduce: no figure could be drawn (see the reasons above)")
