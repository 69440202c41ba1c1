"""``kuri-customizer launch``: the customization app in the browser.

kuri-customizer launch --user alice
kuri-customizer launch --host 0.0.0.0 --port 8080 --no-open-browser   # prints a token URL
kuri-customizer launch --shading full      # the robot's full look even without a GPU
kuri-customizer launch --protocol ranking --modality kinetic --signal idle \
    --study ../shared/clea-study   # study 2's 10 ranking trials for one's own participants
"""

from __future__ import annotations

import socket
import threading
import time
import webbrowser
from pathlib import Path
from typing import Annotated, Any

import typer

from kuri_customizer.cli.common import DataDirOpt, resolve_data_dir
from kuri_customizer.errors import KuriError

HOST_CHECK_S = 3.0
"""How long resolving ``--host`` may take before it counts as unresolvable."""


def check_host(host: str, *, timeout_s: float = HOST_CHECK_S) -> None:
    """Refuse a ``--host`` that does not resolve (within ``timeout_s``) or cannot be bound.

    Raises:
        KuriError: one line naming the host and the reason.
    """

    found: dict[str, Any] = {}

    def resolve() -> None:
        try:
            found["infos"] = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as exc:
            found["error"] = exc

    t = threading.Thread(target=resolve, daemon=True)
    t.start()
    t.join(timeout_s)
    if t.is_alive():
        raise KuriError(f"--host {host}: did not resolve within {timeout_s:g} s")
    if "error" in found:
        reason = getattr(found["error"], "strerror", None) or str(found["error"])
        raise KuriError(f"--host {host}: cannot resolve it ({reason})")
    last: OSError | None = None
    for family, kind, proto, _, addr in found["infos"]:
        try:
            with socket.socket(family, kind, proto) as sock:
                sock.bind((addr[0], 0, *addr[2:]))
            return
        except OSError as exc:
            last = exc
    reason = last.strerror if last is not None and last.strerror else "no usable address"
    raise KuriError(f"--host {host}: cannot listen on this address ({reason})")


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
    shading: Annotated[
        str,
        typer.Option(
            "--shading",
            help="How pages draw the robot until a profile sets Robot → Advanced → Simple "
            "shading: auto (simple when the browser is on this computer and it has no GPU), "
            "full or simple.",
        ),
    ] = "auto",
) -> None:
    """Open the customization app: browse, try on the simulated Kuri, choose, export."""
    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services

    root = resolve_data_dir(data_dir)
    if backend not in ("mujoco", "pybullet"):
        raise KuriError(f"--backend: unknown {backend!r}; expected mujoco or pybullet")
    check_host(host)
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
        shading=shading,
    ).start()
    if app.port != port and port != 0:
        typer.echo(f"port {port} is busy; using {app.port}", err=True)
    typer.echo(f"Kuri Customizer is running at {app.url}", err=False)
    if app.token is not None:
        typer.echo(f"Access token: {app.token} (pages without it get nothing)")
    typer.echo("Press Ctrl+C to stop.")
    if open_browser:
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
