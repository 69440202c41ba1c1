"""A headless viser client over a raw websocket: for tests, benchmarks and smoke checks.

It connects like a browser page (viser counts a client once it sends its first camera
message), keeps reading on a thread so the server never blocks on it, and records the viser
message types it receives.
"""

from __future__ import annotations

import threading

_CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": (1.0, 0.0, 0.0, 0.0),
    "position": (1.0, 0.0, 0.5),
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 720,
    "image_width": 1280,
    "look_at": (0.0, 0.0, 0.3),
    "up_direction": (0.0, 0.0, 1.0),
}


def message_types(raw: object) -> list[str]:
    """Message types in one viser frame (8 + 8 byte sizes, zstd msgpack payload)."""
    import msgspec
    import zstandard

    if not isinstance(raw, bytes) or len(raw) < 16:
        return []
    size = int.from_bytes(raw[:8], "little")
    csize = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + csize], max_output_size=size)
    payload = msgspec.msgpack.decode(inner)
    return [str(m.get("type", "?")) for m in payload.get("messages", ())]


class HeadlessClient:
    """A viser page without a browser, connected to ``url`` (``ws://host:port[/path]``)."""

    def __init__(self, url: str) -> None:
        import msgspec
        import viser
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol

        self.ws = connect(
            url, subprotocols=[Subprotocol(f"viser-v{viser.__version__}")], max_size=None
        )
        self.ws.send(msgspec.msgpack.encode(_CAMERA))
        self.received = 0
        """Frames received."""
        self.bytes = 0
        """Bytes received."""
        self.types: list[str] = []
        """Viser message types received, in order."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                raw = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:
                return
            self.received += 1
            self.bytes += len(raw)
            self.types.extend(message_types(raw))

    def close(self) -> None:
        """Disconnect and stop reading."""
        self._stop.set()
        self.ws.close()
        self._thread.join(timeout=2)
