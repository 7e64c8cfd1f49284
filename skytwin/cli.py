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


@app.command()
def schedule(
    users: int = typer.Option(10, help="number of GUs K (>= 1)"),
    seed: int = typer.Option(0, help="scenario seed (GU positions of scene_from_seed)"),
    method: str = typer.Option(
        "adaptive-sa", help="greedy, random, classic-sa, adaptive-sa, exact, each with +ls"
    ),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Order the GUs of one scenario (the paper's Algorithm 1 by default)."""
    import json
    import time

    import numpy as np

    from skytwin.config import Config
    from skytwin.scheduling import SOLVERS, solve
    from skytwin.world.city import scene_from_seed

    if method not in SOLVERS:
        fail(f"unknown --method {method!r}; allowed: {', '.join(SOLVERS)}")
    if users < 1:
        fail(f"--users must be at least 1, got {users}")
    try:
        cfg = Config().override({"mission.n_users": users})
        users_m = scene_from_seed(cfg, seed).users_m  # a schedule ignores the buildings
        t0 = time.perf_counter()
        res = solve(method, users_m, np.asarray(cfg.uav.start_m), np.random.default_rng(seed))
        seconds = time.perf_counter() - t0
    except ValueError as err:  # ConfigError, SceneGenerationError, exact with K > 16
        fail(str(err))
    order = res.order.tolist()
    if as_json:
        out = {"method": res.method, "users": users, "seed": seed, "order": order}
        typer.echo(json.dumps({**out, "cost_m": res.cost_m, "seconds": seconds}))
        return
    typer.echo(f"method: {res.method}  users: {users}  seed: {seed}")
    typer.echo("order: " + " ".join(map(str, order)))
    typer.echo(f"cost: {res.cost_m:.1f} m\ntime: {1e3 * seconds:.2f} ms")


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


def _budget(scenarios, points, backend, workers, address, models=None, logs=None):
    from experiments.common import TRAIN_DIR, Budget, policies_in

    try:
        return Budget(
            scenarios,
            points,
            backend=backend,
            workers=workers,
            address=address,
            policies=policies_in(models),
            train_dir=logs or TRAIN_DIR,
        )
    except ValueError as err:
        fail(str(err))


_FIGURE_HELP = (
    "sa_convergence, state, trajectory, convergence, served_collisions, datasize, users, "
    "obstacles (a fig_ prefix is fine)"
)


@app.command()
def figure(
    name: str = typer.Argument(..., help=_FIGURE_HELP),
    out: str = typer.Option("results/figures", help="output folder (PNG + CSV)"),
    scenarios: int = typer.Option(50, min=1, help="held-out scenarios per sweep point"),
    points: int = typer.Option(None, min=1, help="sweep points (default: the whole grid)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    workers: int = typer.Option(None, min=1, help="processes / local Ray CPUs (default: all)"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
    models: str = typer.Option(None, help="folder of <method>.pt (default: models/)"),
    logs: str = typer.Option(None, help="folder of training logs <method>.csv (results/train)"),
) -> None:
    """Rebuild one figure of the paper's section V from the shipped logs and policies."""
    registry = _experiments()
    try:
        key = registry.canonical(name)
    except KeyError as err:
        fail(str(err.args[0]))
    budget = _budget(scenarios, points, backend, workers, address, models, logs)
    made = _guard(registry.make_figure, key, out=out, budget=budget)
    typer.echo(f"{key}: wrote {made['png']} and its CSV in {made['seconds']:.0f} s")


def _guard(fn, *args, **kwargs):
    """Run an experiment call; a missing policy or log is a clear error, exit code 2."""
    from skytwin.methods import MethodError

    try:
        return fn(*args, **kwargs)
    except (MethodError, FileNotFoundError, RuntimeError) as err:
        fail(str(err))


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
    models: str = typer.Option(None, help="folder of <method>.pt (default: models/)"),
    logs: str = typer.Option(None, help="folder of training logs <method>.csv (results/train)"),
) -> None:
    """Rebuild every figure of the paper (from the shipped models, or --retrain)."""
    import time

    registry = _experiments()
    names = [n.strip() for n in only.split(",")] if only else list(registry.FIGURES)
    try:
        names = [registry.canonical(n) for n in names]
    except KeyError as err:
        fail(str(err.args[0]))
    points = points or registry.REPRODUCE_POINTS
    budget = _budget(scenarios, points, backend, workers, address, models, logs)
    start = time.perf_counter()
    made = _guard(
        registry.reproduce, names, out, budget, retrain=retrain, steps=steps, echo=typer.echo
    )
    typer.echo(f"reproduce: {len(made)} figures in {time.perf_counter() - start:.0f} s")


def main() -> None:
    """Console entry point."""
    app()
