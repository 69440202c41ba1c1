"""The ``kuri-customizer`` command line.

    kuri-customizer launch --user alice
    kuri-customizer library stats --json

Each area registers its commands from its own module; errors a user can fix are printed as one
line (``error: ...``) with a non-zero exit status, never a traceback.
"""

from __future__ import annotations

import sys

import typer

from kuri_customizer.errors import KuriError

app = typer.Typer(
    name="kuri-customizer",
    help="Personalize how a Kuri robot signals idle, searching, has_item and has_info.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        from kuri_customizer import __version__

        typer.echo(f"kuri-customizer {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Personalize how a Kuri robot signals idle, searching, has_item and has_info."""


def _register() -> None:
    from kuri_customizer.cli import (
        app_cmd,
        evaluate_cmd,
        export_cmd,
        learning_cmd,
        library_cmd,
        robot_cmd,
        suggest_cmd,
    )

    for module in (
        library_cmd,
        robot_cmd,
        learning_cmd,
        suggest_cmd,
        app_cmd,
        export_cmd,
        evaluate_cmd,
    ):
        module.register(app)


_register()


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI, turning user errors into one line on stderr."""
    try:
        app(args=argv, standalone_mode=False)
    except KuriError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except typer.Abort:
        typer.echo("aborted", err=True)
        return 130
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    except Exception as exc:  # click usage errors and the like
        import click

        if isinstance(exc, click.exceptions.UsageError):
            typer.echo(f"error: {exc.format_message()}", err=True)
            return 2
        if isinstance(exc, click.exceptions.ClickException):
            typer.echo(f"error: {exc.format_message()}", err=True)
            return exc.exit_code
        if isinstance(exc, (OSError, ValueError)):
            typer.echo(f"error: {exc}", err=True)
            return 1
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
