"""The ``kuri-customizer`` command line.

    kuri-customizer launch --user alice
    kuri-customizer library stats --json

Each area registers its commands from its own module; errors a user can fix are printed as one
line (``error: ...``) with a non-zero exit status, never a traceback.
"""

from __future__ import annotations

import sqlite3
import sys

import typer

from kuri_customizer.cli import (
    app_cmd,
    doctor_cmd,
    evaluate_cmd,
    export_cmd,
    learning_cmd,
    library_cmd,
    robot_cmd,
    suggest_cmd,
)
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

    for module in (
        library_cmd,
        robot_cmd,
        learning_cmd,
        suggest_cmd,
        app_cmd,
        export_cmd,
        evaluate_cmd,
        doctor_cmd,
    ):
        module.register(app)


_register()


def _usage_error_classes() -> tuple[type[BaseException], ...]:
    """Click's exception classes, and typer's vendored copies where it has them."""
    classes: list[type[BaseException]] = []
    for mod_name in ("click.exceptions", "typer._click.exceptions"):
        try:
            mod = __import__(mod_name, fromlist=["ClickException"])
        except ImportError:
            continue
        for name in ("ClickException", "Abort"):
            cls = getattr(mod, name, None)
            if isinstance(cls, type):
                classes.append(cls)
    return tuple(classes)


def _data_dir_hint(argv: list[str] | None) -> str:
    """The database the command used (for an error message), as well as argv tells."""
    from kuri_customizer import paths

    args = list(sys.argv[1:] if argv is None else argv)
    override = None
    for i, a in enumerate(args):
        if a == "--data-dir" and i + 1 < len(args):
            override = args[i + 1]
        elif a.startswith("--data-dir="):
            override = a.split("=", 1)[1]
    try:
        return str(paths.database_path(paths.data_dir(override, create=False)))
    except Exception:  # noqa: BLE001 - only a hint for the message
        return "kuri.sqlite3"


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI, turning user errors into one line on stderr."""
    try:
        rc = app(args=argv, standalone_mode=False)
    except KuriError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    except _usage_error_classes() as exc:
        fmt = getattr(exc, "format_message", None)
        if fmt is None:  # Abort
            typer.echo("aborted", err=True)
            return 130
        typer.echo(f"error: {' '.join(str(fmt()).split())}", err=True)
        return int(getattr(exc, "exit_code", 2) or 2)
    except (OSError, ValueError) as exc:
        typer.echo(f"error: {' '.join(str(exc).split())}", err=True)
        return 1
    except sqlite3.Error as exc:  # a read that met a lock or a damaged page
        from kuri_customizer import dbhealth

        where = _data_dir_hint(argv)
        typer.echo(f"error: {dbhealth.as_kuri_error(exc, where)}", err=True)
        return 2
    except RecursionError:
        typer.echo("error: input nested too deeply", err=True)
        return 2
    return int(rc) if isinstance(rc, int) else 0


if __name__ == "__main__":
    sys.exit(main())
