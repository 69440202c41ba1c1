"""``kuri-customizer launch``: the customization app in the browser.

kuri-customizer launch --user alice
kuri-customizer launch --host 0.0.0.0 --port 8080 --no-open-browser   # prints a token URL
kuri-customizer launch --protocol ranking --modality kinetic --signal idle \
    --study ../shared/clea-study   # study 2's 10 ranking trials for one's own participants
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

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
    protocol: Annotated[
        str | None,
        typer.Option(
            "--protocol",
            help="ranking: the Rank panel runs study 2's 10 trials × 5 (needs --modality, "
            "--signal, --study).",
        ),
    ] = None,
    modality: Annotated[str | None, typer.Option("--modality", help="Protocol modality.")] = None,
    signal: Annotated[str | None, typer.Option("--signal", help="Protocol signal.")] = None,
    study: Annotated[
        Path | None,
        typer.Option("--study", help="Study folder with exploration/final_signals.csv."),
    ] = None,
) -> None:
    """Open the customization app: browse, try on the simulated Kuri, choose, export."""
    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services

    root = resolve_data_dir(data_dir)
    if backend not in ("mujoco", "pybullet"):
        raise KuriError(f"--backend: unknown {backend!r}; expected mujoco or pybullet")
    services = Services(root, backend=backend, speaker=speaker)
    plan = _protocol(services, root, protocol, modality=modality, signal=signal, study=study)
    app = AppServer(
        root,
        host=host,
        port=port,
        user=user,
        backend=backend,
        speaker=speaker,
        token=token,
        services=services,
        protocol=plan,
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


def _protocol(
    services: Any,
    root: Path,
    protocol: str | None,
    *,
    modality: str | None,
    signal: str | None,
    study: Path | None,
) -> Any:
    """The RankingProtocol of ``--protocol`` (None without it); KuriError on bad options."""
    if protocol is None:
        if modality or signal or study:
            raise KuriError("--modality/--signal/--study: only with --protocol ranking")
        return None
    if protocol != "ranking":
        raise KuriError(f"--protocol: unknown {protocol!r}; expected ranking")
    if not (modality and signal and study):
        raise KuriError("--protocol ranking: give --modality, --signal and --study DIR")
    from kuri_customizer.app.protocol import RankingProtocol

    def library() -> Any:
        if services.library is None:
            raise KuriError("library: still opening; try again in a moment")
        return services.library

    return RankingProtocol.from_study(
        library, study, signal=signal, modality=modality, data_dir=root
    )


def register(app: typer.Typer) -> None:
    """Add ``launch`` to the CLI."""
    app.command("launch")(launch)
