"""``kuri-customizer launch``: the customization app in the browser.

kuri-customizer launch --user alice
kuri-customizer launch --host 0.0.0.0 --port 8080 --no-open-browser   # prints a token URL
"""

from __future__ import annotations

import time
from typing import Annotated

import typer

from kuri_customizer.cli.common import DataDirOpt, resolve_data_dir
from kuri_customizer.errors import KuriError


def launch(
    user: Annotated[
        str | None, typer.Option("--user", help="Open this profile straight away.")
    ] = None,
    host: Annotated[
        str, typer.Option("--host", help="Address to listen on (non-loopback needs a token).")
    ] = "127.0.0.1",
    port: Annotated[
        int, typer.Option("--port", help="Port (the next free one when it is busy).")
    ] = 8080,
    data_dir: DataDirOpt = None,
    backend: Annotated[
        str, typer.Option("--backend", help="Physics backend: mujoco or pybullet.")
    ] = "mujoco",
    speaker: Annotated[
        bool, typer.Option("--speaker", help="Also play sounds on this computer's speaker.")
    ] = False,
    open_browser: Annotated[
        bool,
        typer.Option("--open-browser/--no-open-browser", help="Open the page in a browser."),
    ] = True,
    token: Annotated[
        str | None,
        typer.Option(
            "--token",
            help="Access token pages must present (default: generated "
            "when --host is not a loopback address).",
        ),
    ] = None,
) -> None:
    """Open the customization app: browse, try on the simulated Kuri, choose, export."""
    from kuri_customizer.app.server import AppServer

    root = resolve_data_dir(data_dir)
    if backend not in ("mujoco", "pybullet"):
        raise KuriError(f"--backend: unknown {backend!r}; expected mujoco or pybullet")
    app = AppServer(
        root, host=host, port=port, user=user, backend=backend, speaker=speaker, token=token
    ).start()
    if app.port != port and port != 0:
        typer.echo(f"port {port} is busy; using {app.port}", err=True)
    typer.echo(f"Kuri Customizer is running at {app.url}", err=False)
    if app.token is not None:
        typer.echo(f"Access token: {app.token} (pages without it get nothing)")
    typer.echo("Press Ctrl+C to stop.")
    if open_browser:
        import webbrowser

        webbrowser.open(app.url)
    try:
        while True:
            time.sleep(1.0)
    finally:
        app.stop()


def register(app: typer.Typer) -> None:
    """Add ``launch`` to the CLI."""
    app.command("launch")(launch)
