"""The app's server: one viser server, one :class:`~kuri_customizer.app.page.Page` per page.

    from kuri_customizer.app.server import AppServer
    app = AppServer(data_dir, port=8080).start()
    print(app.url)

Nothing goes to viser's shared ``server.scene`` / ``server.gui``: each connected page gets
its own robot, player and panels through the per-client handles. When the server listens on
a non-loopback address, a page must present the access token (it is part of the printed
URL); a page without it receives no scene or GUI at all.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import ipaddress
import secrets
import threading
import urllib.parse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kuri_customizer.app import viser_compat
from kuri_customizer.app.page import Page
from kuri_customizer.app.scene import simple_shading_by_default
from kuri_customizer.app.services import LibraryStatus, Services
from kuri_customizer.errors import KuriError

if TYPE_CHECKING:
    from viser import ClientHandle, ViserServer

TOKEN_PATH = "/kuri-token-"


def release_memory() -> None:
    """Collect garbage and hand freed heap back to the system (glibc ``malloc_trim``)."""

    gc.collect()
    name = ctypes.util.find_library("c")
    if not name:
        return
    try:
        libc = ctypes.CDLL(name)
        trim = getattr(libc, "malloc_trim", None)
        if trim is not None:
            trim(0)
    except OSError:  # not glibc: nothing to trim
        pass


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host in ("localhost", "localhost.localdomain"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class AppServer:
    """Serves the customization app.

    Args:
        data_dir: The user data directory.
        host: Address to listen on (127.0.0.1 unless the user asks otherwise).
        port: Preferred port; when busy the next free one is used (see :attr:`port`).
        user: Open this profile on every new page (``--user``).
        backend: Physics backend for the players.
        speaker: Also play sounds on this machine's speaker.
        token: Access token; generated when ``host`` is not loopback and none is given.
        services: Ready-made services (tests).
        protocol: A :class:`~kuri_customizer.app.protocol.RankingProtocol` every page's Rank
            panel runs (``launch --protocol ranking``); None = free ranking.
        shading: How pages draw the robot until a profile sets its switch
            (:func:`~kuri_customizer.app.scene.simple_shading_by_default`; ``launch`` gives
            ``auto``, tests and benchmarks the full look).
    """

    def __init__(
        self,
        data_dir: Path,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        user: str | None = None,
        backend: str = "mujoco",
        speaker: bool = False,
        token: str | None = None,
        services: Services | None = None,
        protocol: Any = None,
        shading: str = "full",
    ) -> None:
        if not 0 <= int(port) <= 65535:
            raise KuriError(f"--port: {port} is not a port number; expected 0-65535")
        if backend not in ("mujoco", "pybullet"):
            raise KuriError(f"--backend: unknown {backend!r}; expected mujoco or pybullet")
        self.host = host
        self.requested_port = int(port)
        self.user = user
        self.protocol = protocol
        simple = simple_shading_by_default(shading, local=is_loopback(host))
        self.services = services or Services(Path(data_dir), backend=backend, speaker=speaker)
        self.services.default_display["simple_shading"] = simple
        if token is None and not is_loopback(host):
            token = secrets.token_urlsafe(16)
        if token is not None and not token.replace("-", "").replace("_", "").isalnum():
            raise KuriError("--token: use letters, digits, '-' and '_' only")
        self.token = token
        self.pages: dict[int, Page] = {}
        self.rejected: list[int] = []
        self._lock = threading.RLock()
        self._close_lock = threading.Lock()
        self._stopped = False
        self.server: ViserServer | None = None
        self._opener: threading.Thread | None = None

    # ------------------------------------------------------------------- life
    def start(self, *, open_library: bool = True) -> AppServer:
        """Start listening; the library opens (or builds) in the background."""
        import viser

        viser_compat.check_version()
        self.server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False)
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        if open_library and not self.services.status.ready:
            self._opener = threading.Thread(
                target=self.services.open,
                kwargs={"progress": self._progress},
                name="kuri-library",
                daemon=True,
            )
            self._opener.start()
        elif self.services.store is None:
            self.services.open(progress=self._progress)
        return self

    def stop(self) -> None:
        """Stop every page's player, the learning threads and the server.

        When this returns no page touches the store any more (a late disconnect sees the
        server stopped), so the caller may close it.
        """
        with self._close_lock:
            self._stopped = True
            with self._lock:
                pages = list(self.pages.values())
                self.pages.clear()
            for page in pages:
                page.close()
        self.services.close()
        if self.server is not None:
            self.server.stop()
            self.server = None

    @property
    def port(self) -> int:
        """The port actually bound (the next free one when the requested one was busy)."""
        assert self.server is not None, "AppServer.start() first"
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """The address to open in a browser (with the token when one is required)."""
        host = self.host
        if host in ("0.0.0.0", "::", ""):
            host = "127.0.0.1"
        shown = f"[{host}]" if ":" in host else host
        base = f"http://{shown}:{self.port}/"
        if self.token is None:
            return base
        ws = f"ws://{shown}:{self.port}{TOKEN_PATH}{self.token}"
        return base + "?websocket=" + urllib.parse.quote(ws, safe=":/")

    def wait_library(self, timeout: float | None = None) -> bool:
        """Block until the library is open (True) or ``timeout`` passed."""
        return self.services.wait_ready(timeout) and self.services.status.ready

    # ---------------------------------------------------------------- clients
    def _authorized(self, client: ClientHandle) -> bool:
        if self.token is None:
            return True
        path = viser_compat.client_request_path(self.server, client.client_id)
        if path is None:
            return False
        return secrets.compare_digest(path.partition("?")[0], TOKEN_PATH + self.token)

    def _connect(self, client: ClientHandle) -> None:
        if self._stopped:
            return
        if not self._authorized(client):
            self.rejected.append(client.client_id)
            self._hang_up(client)
            return
        page = Page(client, self.services, default_user=self.user, on_change=self._changed)
        page.session.protocol = self.protocol
        with self._lock:
            self.pages[client.client_id] = page
        if self.services.status.ready:
            page.build()
        threading.Thread(target=page.start_player, daemon=True).start()

    def _hang_up(self, client: ClientHandle) -> None:
        """Close the websocket of a page that did not present the token."""
        viser_compat.close_client(self.server, client.client_id, 1008, "access token required")

    def _disconnect(self, client: ClientHandle) -> None:
        """A page left: stop and free its player (physics, threads), end its store session,
        drop the user's cached suggester when no other page of theirs is open, and hand the
        freed memory back to the system."""
        with self._close_lock:
            if self._stopped:
                return
            with self._lock:
                page = self.pages.pop(client.client_id, None)
            if page is None:
                return
            user = page.session.user
            page.close()
            page.scene = page.output = None
            with self._lock:
                still_open = user is not None and any(
                    p.session.user == user for p in self.pages.values()
                )
            if user is not None and not still_open:
                self.services.release_user(user)
        release_memory()

    def _progress(self, status: LibraryStatus) -> None:
        with self._lock:
            pages = list(self.pages.values())
        for page in pages:
            page.guard(lambda page=page: page.library_progress(status))()

    def _changed(self, source: Page, user: str) -> None:
        with self._lock:
            peers = [p for p in self.pages.values() if p is not source and p.session.user == user]
        for page in peers:
            page.guard(page.refresh_from_store)()

    def page_of(self, user: str) -> list[Page]:
        """The pages bound to ``user`` (tests, diagnostics)."""
        with self._lock:
            return [p for p in self.pages.values() if p.session.user == user]
