"""``skytwin schedule``, ``skytwin suites`` and ``skytwin methods``: what there is to fly.

Commands of the ``skytwin`` command line (:mod:`skytwin.jobs.cli` registers them on its
app): one scenario's GU order, the scenario suites with their measured difficulty, and
the registered methods with their tags, axes and shipped runs. They live apart from
``cli.py`` so that each command group is one module; behaviour, options and help texts
are those of the app.
"""

from __future__ import annotations

from pathlib import Path

import typer

from skytwin.jobs.options import fail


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


def suites(
    cities: int = typer.Option(20, min=1, help="held-out cities (or GU draws) per suite"),
    measure: bool = typer.Option(
        False, help="fly the fixed rule and the oracle now and keep the times (minutes)"
    ),
    only: str = typer.Option(None, help="comma-separated suites (default: all)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """List the scenario suites with their measured difficulty."""
    import json

    from skytwin.outputs import write_text
    from skytwin.paths import results_dir, shipped
    from skytwin.suites import SuiteError, load_suite, suite_names
    from skytwin.suites.difficulty import built_up, geometry, load_measured, measured_path
    from skytwin.suites.difficulty import measure as fly

    names = [n.strip() for n in only.split(",")] if only else list(suite_names())
    try:
        chosen = [load_suite(n) for n in names]
    except SuiteError as err:
        fail(str(err))
    rows = {}
    for suite in chosen:
        draws = min(cities, SCENE_SUITE_DRAWS) if suite.scene else cities
        row = {"description": suite.description, "sources": list(suite.sources)}
        row |= geometry(suite.config, draws, suite.scene)
        if suite.itu:
            row["itu"] = suite.itu | {"reached": built_up(suite.config, draws, suite.scene)}
        if measure:
            times = fly(suite.config, cities, suite.scene)
            write_text(measured_path(results_dir(), suite.name), json.dumps(times, indent=2) + "\n")
        row["measured"] = load_measured(results_dir(), suite.name) or load_measured(
            shipped("results"), suite.name
        )
        rows[suite.name] = row
    if as_json:
        typer.echo(json.dumps(rows))
        return
    for name, row in rows.items():
        typer.echo(_suite_line(name, row))


SCENE_SUITE_DRAWS = 5
"""GU draws the geometry of a suite on a shipped scene is listed over (loading is slow)."""


def _suite_line(name: str, row: dict) -> str:
    """One suite as text: description, geometry, measured times."""
    text = (
        f"{name}: {row['description']}\n  buildings above the ceiling "
        f"{row['above_ceiling_share']:.0%}, schedule legs meeting one "
        f"{row['legs_blocked_share']:.0%} ({row['cities']} cities)"
    )
    if "itu" in row:
        itu, got = row["itu"], row["itu"]["reached"]
        text += (
            f"\n  ITU-R P.1410 alpha {got['alpha']:.3f} (preset {itu['alpha']}), beta "
            f"{got['beta_per_km2']:.0f}/km^2 ({itu['beta_per_km2']}), gamma {got['gamma_m']:.1f} m "
            f"({itu['gamma_m']}), reached over {got['cities']} cities"
        )
    m = row["measured"]
    if not m:
        return text + "\n  mission times: not measured (skytwin suites --measure)"
    from skytwin.suites.difficulty import FIXED_RULE, ORACLE

    def part(method: str) -> str:
        r = m[method]
        t = r["mission_time_s_mean"]
        return f"{method} {t:.1f} s ({r['completion_rate']:.0%})" if t else f"{method} -"

    ratio = ""
    if m[FIXED_RULE]["mission_time_s_mean"] and m[ORACLE]["mission_time_s_mean"]:
        ratio = f", {m[FIXED_RULE]['mission_time_s_mean'] / m[ORACLE]['mission_time_s_mean']:.2f} x"
    return text + f"\n  {part(FIXED_RULE)}, {part(ORACLE)}{ratio} ({m['cities']} cities)"


METHOD_AXES = (
    "algo", "planner", "shield", "state", "frame", "preset", "substitute", "boundary",
    "footprint", "reward", "action", "rule", "teacher", "residual", "train_obstacle_ratio",
    "one_change",
)  # fmt: skip
"""The fields of :class:`skytwin.methods.Method` that ``skytwin methods`` shows as axes."""


def methods_command(
    tag: str = typer.Option(
        None, help="only the methods with this tag: paper, one-change, recommended, ..."
    ),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """List every registered method: kind, tags, axes and its shipped runs."""
    import json

    from skytwin.methods import METHODS, MODELS_DIR, MethodError, tagged

    try:
        names = tagged(tag) if tag is not None else list(METHODS)
    except MethodError as err:
        fail(str(err))
    rows = {name: _method_row(METHODS[name], MODELS_DIR) for name in names}
    if as_json:
        typer.echo(json.dumps(rows))
        return
    _print_methods(rows)


def _method_row(m, models: Path) -> dict:
    """One method as data: kind, tags, its axes, and its shipped policy and runs."""
    from skytwin.learning.seed_runs import run_policies

    row = {"kind": m.kind, "tags": list(m.tags), "description": m.description}
    for axis in METHOD_AXES:
        value = getattr(m, axis)
        row[axis] = list(value) if isinstance(value, tuple) else value
    row["shipped"] = (models / f"{m.name}.pt").is_file()  # models/<name>.pt
    row["runs"] = len(run_policies(m.name, models))  # models/<name>/seed-*.pt
    return row


def _print_methods(rows: dict[str, dict]) -> None:
    """The rows of ``skytwin methods`` as one table (rich), wide when piped."""
    from rich.console import Console
    from rich.table import Table

    def cell(value) -> str:
        if value is None or value is False:
            return "-"
        if value is True:
            return "yes"
        if isinstance(value, list):
            return ", ".join(str(v) for v in value) or "-"
        return str(value)

    unused = {  # the defaults an axis keeps where it means nothing, as in docs/concepts.md
        "preset": lambda row: row["kind"] != "learned",
        "state": lambda row: row["kind"] == "planner",
        "frame": lambda row: row["kind"] == "planner",
    }
    table_rows = {
        name: row | {a: None for a, skip in unused.items() if skip(row)}
        for name, row in rows.items()
    }
    shown = [
        a
        for a in METHOD_AXES
        if a != "one_change"  # the tag says it; the text is in --json
        and any(row[a] not in (None, False) for row in table_rows.values())
    ]
    table = Table(
        title=f"{len(rows)} methods; policy: <models>/<name>.pt shipped, runs: "
        "<models>/<name>/seed-*.pt (--json: every field)",
        title_justify="left",
    )
    for column in ("method", "kind", "tags", *shown, "policy", "runs"):
        table.add_column(column, no_wrap=column == "method")
    for name, row in table_rows.items():
        axes = (cell(row[a]) for a in shown)
        table.add_row(name, row["kind"], cell(row["tags"]), *axes, cell(row["shipped"]),
                      str(row["runs"]))  # fmt: skip
    console = Console()
    if not console.is_terminal:  # a pipe or a file: one row a line, not wrapped at 80
        console = Console(width=400)
    console.print(table)
