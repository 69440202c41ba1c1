"""A full-screen page for a screen device on the robot (the real Kuri has none).

    server = ScreenServer(host="127.0.0.1", port=8090).start()
    server.show(gif_bytes)            # the page swaps to the new animation within a second
    print(server.url); ...; server.stop()

As in the study, a tablet or display on the robot opens the page; it shows the current
animation full screen on black and polls ``/state.json`` to pick up the next signal.
"""

from __future__ import annotations

import html
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from kuri_customizer.errors import KuriError

_PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>{title}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>html,body{{margin:0;height:100%;background:#000;overflow:hidden}}
img{{width:100vmin;height:100vmin;object-fit:contain;position:absolute;inset:0;margin:auto;
image-rendering:auto}}</style></head>
<body><img id="a" alt="" src="animation.gif?v={version}">
<script>
let v = {version};
async function poll() {{
  try {{
    const s = await (await fetch("state.json", {{cache: "no-store"}})).json();
    if (s.version !== v) {{ v = s.version; document.getElementById("a").src = "animation.gif?v=" + v; }}
  }} catch (e) {{}}
  setTimeout(poll, 500);
}}
poll();
</script></body></html>
"""

_BLANK_GIF = (
    b"GIF89a\x01\x00\x01\x00\x80\x00\x00\x00\x00\x00\x00\x00\x00!\xf9\x04\x01\x00\x00\x00\x00,"
    b"\x00\x00\x00\x00\x01\x00\x01\x00\x00\x02\x02D\x01\x00;"
)


class ScreenServer:
    """A tiny HTTP server for the animation page (127.0.0.1 by default)."""

    def __init__(self, *, host: str = "127.0.0.1", port: int = 0, title: str = "Kuri") -> None:
        """Create (not start) the server; ``port`` 0 picks a free one."""
        self.host = host
        self.port = port
        self.title = title
        self._gif = _BLANK_GIF
        self._version = 0
        self._lock = threading.Lock()
        self._httpd: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://{self.host}:{self.port}/"

    def show(self, gif: bytes | None) -> None:
        """Show this GIF (None: a black screen)."""
        with self._lock:
            self._gif = gif or _BLANK_GIF
            self._version += 1

    def _state(self) -> tuple[bytes, int]:
        with self._lock:
            return self._gif, self._version

    def start(self) -> ScreenServer:
        """Start serving in a daemon thread.

        Raises:
            KuriError: when the address cannot be bound.
        """
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:  # quiet
                return

            def do_GET(self) -> None:  # noqa: N802 - http.server's name
                gif, version = server._state()
                route = self.path.split("?", 1)[0]
                if route in ("/", "/index.html"):
                    body = _PAGE.format(title=html.escape(server.title), version=version).encode()
                    self._send(200, "text/html; charset=utf-8", body)
                elif route == "/animation.gif":
                    self._send(200, "image/gif", gif)
                elif route == "/state.json":
                    self._send(200, "application/json", json.dumps({"version": version}).encode())
                else:
                    self._send(404, "text/plain", b"not found")

            def _send(self, code: int, ctype: str, body: bytes) -> None:
                self.send_response(code)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

        try:
            self._httpd = ThreadingHTTPServer((self.host, self.port), Handler)
        except OSError as exc:
            raise KuriError(
                f"screen: cannot listen on {self.host}:{self.port} ({exc.strerror})"
            ) from exc
        self._httpd.daemon_threads = True
        self.port = int(self._httpd.server_address[1])
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving."""
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None

    def __enter__(self) -> ScreenServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
