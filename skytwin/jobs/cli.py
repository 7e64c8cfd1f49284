"""The ``skytwin`` command line. Each command is a thin wrapper over a library call.

Bad input (an unknown method, an impossible scenario, a missing policy file, an output
path that cannot be written, a bad config or override) exits with code 2 and a one-line
message naming the value and what is allowed, before any work. Every command that
builds a scenario takes ``--config FILE.toml`` and repeatable ``--set section.field=value``.

This module holds the app, its ``--version`` and warning callback, ``version`` and the
entry point; the commands live one group a module (``cli_info``: schedule, suites,
methods; ``cli_train``; ``cli_missions``: evaluate, mission; ``cli_scenes``: view and the
``scene`` sub-app; ``cli_radio``: the ``radio`` sub-app; ``cli_figures``: figure,
reproduce; ``cli_reports``: report, unbeaten, recheck, hard, study, diagnose) and are
registered below, in the order ``skytwin --help`` lists them. The options and checks
they share are in :mod:`skytwin.jobs.options`.
"""

from __future__ import annotations

import typer

from skytwin.jobs import (
    cli_figures,
    cli_info,
    cli_missions,
    cli_radio,
    cli_reports,
    cli_scenes,
    cli_train,
)

HELP = "The skytwin command line: DT-assisted UAV trajectory design (run, train, evaluate, plot)."
app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help=HELP,
    rich_markup_mode=None,  # help texts hold literal brackets: skytwin[osm], units [m]
)


@app.command()
def version() -> None:
    """Print the skytwin version."""
    from skytwin import __version__

    typer.echo(__version__)


def _version_flag(value: bool) -> None:
    if value:
        version()
        raise typer.Exit()


@app.callback()
def _main(
    show_version: bool = typer.Option(
        False, "--version", callback=_version_flag, is_eager=True, help="print the version"
    ),
) -> None:
    """The skytwin command line: DT-assisted UAV trajectory design (run, train, evaluate)."""
    import warnings

    shown: set[str] = set()

    def one_line(message, category, filename, lineno, file=None, line=None) -> None:
        if str(message) not in shown:  # once per run, wherever it was raised
            shown.add(str(message))
            typer.secho(f"warning: {message}", fg=typer.colors.YELLOW, err=True)

    warnings.showwarning = one_line


app.command()(cli_info.schedule)
app.command()(cli_train.train)
app.command()(cli_missions.evaluate)
app.command()(cli_missions.mission)
app.command()(cli_scenes.view)
app.add_typer(cli_scenes.scene_app, name="scene")
app.add_typer(cli_radio.radio_app, name="radio")
app.command()(cli_info.suites)
app.command("methods")(cli_info.methods_command)
app.command()(cli_figures.figure)
app.command()(cli_figures.reproduce)
app.command()(cli_reports.report)
app.command()(cli_reports.unbeaten)
app.command()(cli_reports.recheck)
app.command()(cli_reports.hard)
app.command()(cli_reports.study)
app.command()(cli_reports.diagnose)


def main() -> None:
    """Console entry point."""
    app()
