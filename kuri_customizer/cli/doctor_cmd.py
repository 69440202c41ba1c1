"""``kuri-customizer doctor``: check the database; salvage a damaged one into a new file."""

from __future__ import annotations

from typing import Annotated

import typer

from kuri_customizer.cli.common import DataDirOpt, JsonOpt, print_json, resolve_data_dir


def doctor_cmd(
    force: Annotated[
        bool, typer.Option("--force", help="Rebuild the file even when the check passes.")
    ] = False,
    data_dir: DataDirOpt = None,
    json: JsonOpt = False,
) -> None:
    """Check kuri.sqlite3 (PRAGMA integrity_check); when damaged, copy every readable user row
    into a new file and keep the damaged one as kuri.sqlite3.damaged-<stamp>."""
    from kuri_customizer.doctor import doctor

    report = doctor(resolve_data_dir(data_dir), force=force)
    if json:
        print_json(
            {
                "status": report.status,
                "detail": report.detail,
                "salvaged": report.salvaged,
                "dropped": report.dropped,
                "unreadable": report.unreadable,
                "kept": [str(p) for p in report.kept],
            }
        )
        return
    if report.status != "repaired":
        typer.echo(report.detail)
        return
    typer.echo(f"damaged: {report.detail}")
    for table, n in report.salvaged.items():
        typer.echo(f"  {table}: {n} rows salvaged")
    if report.dropped:
        typer.echo(f"  {report.dropped} rows dropped (their parent row was unreadable)")
    for what in report.unreadable:
        typer.echo(f"  unreadable: {what}")
    for p in report.kept:
        typer.echo(f"kept the damaged file as {p}")
    typer.echo("the builtin library is rebuilt by the next command (about 2 minutes)")


def register(app: typer.Typer) -> None:
    """Add this area's commands to app."""
    app.command("doctor")(doctor_cmd)
