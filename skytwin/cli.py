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


def main() -> None:
    """Console entry point."""
    app()
