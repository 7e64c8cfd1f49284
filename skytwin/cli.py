"""The ``skytwin`` command line. Each command is a thin wrapper over a library call.

Bad input (an unknown method, an impossible scenario, a missing policy file) exits
with code 2 and a one-line message naming the value and what is allowed.
"""

from __future__ import annotations

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__.splitlines()[0])


def fail(message: str) -> None:
    """Print a clear error and exit with code 2 (bad input), no traceback."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=2)


@app.command()
def version() -> None:
    """Print the skytwin version."""
    from skytwin import __version__

    typer.echo(__version__)


def _experiments():
    """The figure registry; ``experiments/`` lives beside the package, outside it."""
    import sys
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[1])
    if root not in sys.path:
        sys.path.insert(0, root)
    try:
        from experiments import registry
    except ImportError as err:
        fail(f"the experiments/ folder of a source checkout is needed here ({err})")
    return registry


def _budget(scenarios, points, backend, workers, address):
    from experiments.common import Budget

    try:
        return Budget(scenarios, points, backend=backend, workers=workers, address=address)
    except ValueError as err:
        fail(str(err))


@app.command()
def figure(
    name: str = typer.Argument(
        ...,
        help="sa_convergence, state, trajectory, convergence, "
        "served_collisions, datasize, users, obstacles (a fig_ prefix is fine)",
    ),
    out: str = typer.Option("results/figures", help="output folder (PNG + CSV)"),
    scenarios: int = typer.Option(50, min=1, help="held-out scenarios per sweep point"),
    points: int = typer.Option(None, min=1, help="sweep points (default: the whole grid)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    workers: int = typer.Option(None, min=1, help="processes / local Ray CPUs (default: all)"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
) -> None:
    """Rebuild one figure of the paper's section V from the shipped logs and policies."""
    registry = _experiments()
    try:
        key = registry.canonical(name)
    except KeyError as err:
        fail(str(err.args[0]))
    budget = _budget(scenarios, points, backend, workers, address)
    made = registry.make_figure(key, out=out, budget=budget)
    typer.echo(f"{key}: wrote {made['png']} and its CSV in {made['seconds']:.0f} s")


@app.command()
def reproduce(
    retrain: bool = typer.Option(False, help="train the four methods first (hours)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
    workers: int = typer.Option(None, min=1, help="processes / local Ray CPUs (default: all)"),
    out: str = typer.Option("results/figures", help="output folder (PNG + CSV)"),
    scenarios: int = typer.Option(50, min=1, help="held-out scenarios per sweep point"),
    points: int = typer.Option(None, min=1, help="sweep points (default: reproduce's budget)"),
    steps: int = typer.Option(None, min=1, help="with --retrain: env steps per method"),
    only: str = typer.Option(None, help="comma-separated figure names (default: all)"),
) -> None:
    """Rebuild every figure of the paper (from the shipped models, or --retrain)."""
    registry = _experiments()
    names = [n.strip() for n in only.split(",")] if only else list(registry.FIGURES)
    try:
        names = [registry.canonical(n) for n in names]
    except KeyError as err:
        fail(str(err.args[0]))
    budget = _budget(scenarios, points or registry.REPRODUCE_POINTS, backend, workers, address)
    for made in registry.reproduce(
        names, out, budget, retrain=retrain, steps=steps, echo=typer.echo
    ):
        typer.echo(f"{made['name']}: {made['png']} ({made['seconds']:.0f} s)")


def main() -> None:
    """Console entry point."""
    app()
