"""``skytwin report``, ``unbeaten``, ``recheck``, ``hard``, ``study`` and ``diagnose``.

Commands of the ``skytwin`` command line (:mod:`skytwin.jobs.cli` registers them on its
app) over the report modules of :mod:`skytwin.experiments`: the generated tables of the
README and the docs pages (:mod:`~skytwin.experiments.tables.report`), the reference's check
(:mod:`~skytwin.experiments.diagnostics.unbeaten`), the committed evaluations flown again
(:mod:`~skytwin.experiments.diagnostics.recheck`), the hard suites' and the study's tables
(:mod:`~skytwin.experiments.tables.hard`, :mod:`~skytwin.experiments.tables.study`) and
what a method does on held-out cities (:mod:`~skytwin.experiments.diagnostics.diagnose`).
Those modules hold the work; these commands parse the options, check them (bad input
exits 2 with one line, :func:`~skytwin.jobs.options.fail`) and print.
"""

from __future__ import annotations

import math
from pathlib import Path

import typer

from skytwin.jobs.options import CONFIG, SETS, _method_or_fail, config_from, fail

_BOOTSTRAP_HELP = (
    "the intervals over runs: runs (whole runs resampled) or stratified (rliable's "
    "stratified bootstrap, each city's runs apart)"
)

READMES = typer.Option(
    None, "--readme", help="fill the generated blocks of this Markdown file (repeatable)"
)


def _bootstrap(value: str) -> str:
    """``--bootstrap`` if it is one of ``runstats.BOOTSTRAPS``, or exit 2."""
    from skytwin.experiments.statistics.runstats import BOOTSTRAPS

    if value not in BOOTSTRAPS:
        fail(f"--bootstrap {value!r}: one of {', '.join(BOOTSTRAPS)}")
    return value


def _folder(value: str, option: str, what: str) -> Path:
    """``value`` as an existing folder, or exit 2 naming it and what it should hold."""
    path = Path(value)
    if not path.is_dir():
        fail(f"{option} {value!r} is not a folder ({what})")
    return path


def report(
    folder: str = typer.Argument(
        None, help="folder of figure CSVs whose tables to print (default results/figures)"
    ),
    pages: bool = typer.Option(
        False, "--pages", help="refresh every generated table of the README and the docs pages"
    ),
    readme: list[str] = READMES,
) -> None:
    """Print the figures' and the held-out evaluation's tables, or refresh the pages'."""
    given = [name for name, on in (("FOLDER", folder), ("--pages", pages), ("--readme", readme))
             if on]  # fmt: skip
    if len(given) > 1:
        fail(f"{' and '.join(given)}: give one (print a folder's tables, or fill pages)")
    from skytwin.experiments.tables import pages as pg
    from skytwin.experiments.tables import report as rep

    if pages:
        for name, done in pg.fill_pages().items():
            typer.echo(f"{name}: filled {', '.join(done)}")
        return
    if readme:
        paths = [Path(p) for p in readme]
        for path in paths:
            if not path.is_file():
                fail(f"--readme {str(path)!r} is not a file (a Markdown page with blocks)")
        blocks = pg.page_blocks()
        for path in paths:
            typer.echo(f"{path}: filled {', '.join(pg.fill_markdown(path, blocks))}")
        return
    where = _folder(folder, "FOLDER", "a folder of figure CSVs") if folder else rep.FIGURES_DIR
    text = rep.tables(where)
    if text:
        typer.echo(text)


def unbeaten(
    root: str = typer.Option(None, help="evaluations folder (default results/evaluation)"),
    tolerance: float = typer.Option(
        0.0, help="a mission beats the reference when faster by more than this [s] (>= 0)"
    ),
) -> None:
    """Count the committed missions that beat planner-oracle on its city (nothing is flown)."""
    folder = _folder(root, "--root", "a folder of evaluations") if root else None
    if math.isnan(tolerance) or tolerance < 0:
        fail(f"--tolerance {tolerance}: a number of seconds >= 0")
    from skytwin.experiments.diagnostics.unbeaten import measure, report_lines

    typer.echo("\n".join(report_lines(*measure(folder, tolerance))))


def recheck(
    seeds: str = typer.Option("0:100", help="held-out scenarios A:B to fly again"),
    folder: str = typer.Option(
        None,
        help="folder of committed <method>.json (default results/evaluation; "
        "results/evaluation/regulated-heavy: a suite's)",
    ),
) -> None:
    """Fly every committed evaluation again and compare it with what was committed.

    Exit code 0 when every difference is a float within tolerance, 1 otherwise.
    """
    import json

    from skytwin.evaluate import parse_seeds
    from skytwin.experiments.diagnostics import recheck as rc
    from skytwin.paths import results_dir
    from skytwin.threads import set_torch_threads

    try:
        indices = parse_seeds(seeds)
    except ValueError as err:
        fail(str(err))
    where = Path(folder) if folder else results_dir() / "evaluation"
    if not where.is_dir() or not any(where.glob("*.json")):
        fail(f"--folder {str(where)!r} holds no evaluation (*.json)")
    set_torch_threads(1)
    try:
        result = rc.recheck(where, indices)
    except ValueError as err:  # a committed file naming an unknown method, a bad config
        fail(str(err))
    typer.echo(json.dumps(result))
    if not all(v["within_tolerance"] for v in result.values()):
        raise typer.Exit(code=1)


def hard(
    suite: str = typer.Option(
        "regulated-heavy", help="suite whose committed evaluations to tabulate (skytwin suites)"
    ),
    bootstrap: str = typer.Option("runs", help=_BOOTSTRAP_HELP),
) -> None:
    """Print a hard suite's tables as Markdown, from its committed evaluations."""
    from skytwin.experiments.figures.fig_card import evaluation_folder
    from skytwin.experiments.tables.hard import tables
    from skytwin.suites import suite_names

    bootstrap = _bootstrap(bootstrap)
    folder = evaluation_folder(suite)
    if not folder.is_dir():
        done = [s for s in suite_names() if evaluation_folder(s).is_dir()]
        fail(f"--suite {suite!r}: no evaluations in {folder}; evaluated: {', '.join(done)}")
    try:
        text = tables(folder, bootstrap)
    except ValueError as err:  # runs whose cities are not the oracle's (runstats)
        fail(f"--suite {suite!r}: {err}")
    typer.echo(text, nl=False)


def study(bootstrap: str = typer.Option("runs", help=_BOOTSTRAP_HELP)) -> None:
    """Print the paper's claims over training runs on the paper cities, as Markdown."""
    from skytwin.experiments.tables.study import blocks

    bootstrap = _bootstrap(bootstrap)
    try:
        found = blocks(bootstrap)
    except ValueError as err:  # runs whose cities are not the oracle's (runstats)
        fail(str(err))
    for text in found.values():
        typer.echo(text + "\n")


def _count(text: str) -> int:
    """The N of ``diagnose``: a positive integer, or exit 2."""
    if not text.isdigit() or int(text) < 1:
        fail(f"N (cities to fly) must be a positive integer, got {text!r}")
    return int(text)


def diagnose(
    method: str = typer.Argument(..., help="method to fly (skytwin methods)"),
    missions: str = typer.Argument(
        None, metavar="N", help="held-out cities to fly, the first N (default 10)"
    ),
    policy: str = typer.Argument(
        None, help="policy file instead of models/<method>.pt, e.g. models/<m>/seed-<s>.pt"
    ),
    crashes: str = typer.Option(
        None,
        "--crashes",
        metavar="A:B",
        help="explain every crash of the shipped policy on held-out cities A..B-1 instead",
    ),
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """What a method does on held-out cities (its actions, why moves were vetoed), as JSON."""
    import json

    cfg = config_from(config, sets)
    _method_or_fail(method, policy)
    from skytwin.experiments.diagnostics import diagnose as diag

    if crashes is not None:
        from skytwin.evaluate import parse_seeds

        if missions is not None or policy is not None:
            fail("--crashes A:B flies the shipped policy on cities A..B-1: give no N or POLICY")
        try:
            found = diag.crashes(method, parse_seeds(crashes, "--crashes"), cfg)
        except ValueError as err:
            fail(str(err))
    else:
        n = _count(missions) if missions is not None else 10
        try:
            found = diag.diagnose(method, n, cfg, policy_path=policy)
        except ValueError as err:  # MethodError: a missing or unusable policy file
            fail(str(err))
    typer.echo(json.dumps(found))
