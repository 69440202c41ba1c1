"""A headless viser client over a raw websocket: for tests, benchmarks and smoke checks.

It connects like a browser page (viser counts a client once it sends its first camera
message), keeps reading on a thread so the server never blocks on it, and records the viser
message types it receives (and the messages of the types it is asked to keep).
"""

from __future__ import annotations

import threading
from collections.abc import Collection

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


def decode_messages(raw: object) -> list[dict]:
    """The messages of one viser frame (8 + 8 byte sizes, zstd msgpack payload)."""
    import msgspec
    import zstandard

    if not isinstance(raw, bytes) or len(raw) < 16:
        return []
    size = int.from_bytes(raw[:8], "little")
    csize = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + csize], max_output_size=size)
    payload = msgspec.msgpack.decode(inner)
    return [m for m in payload.get("messages", ()) if isinstance(m, dict)]


def message_types(raw: object) -> list[str]:
    """Message types in one viser frame."""
    return [str(m.get("type", "?")) for m in decode_messages(raw)]


class HeadlessClient:
    """A viser page without a browser, connected to ``url`` (``ws://host:port[/path]``).

    Messages whose type is in ``keep`` are kept, decoded, in :attr:`kept`.
    """

    def __init__(self, url: str, *, keep: Collection[str] = ()) -> None:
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
        self._keep = frozenset(keep)
        self.kept: list[dict] = []
        """The received messages of the kept types, in order."""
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
            messages = decode_messages(raw)
            self.types.extend(str(m.get("type", "?")) for m in messages)
            self.kept.extend(m for m in messages if m.get("type") in self._keep)

    def set_value(self, handle: object, value: object) -> None:
        """Change a GUI input's value as a person would in the page (``handle``: the
        server's viser GUI handle of it; viser names it by a private uuid)."""
        import msgspec

        uuid = handle._impl.uuid  # type: ignore[attr-defined]
        self.ws.send(
            msgspec.msgpack.encode(
                {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}}
            )
        )

    def close(self) -> None:
        """Disconnect and stop reading."""
        self._stop.set()
        self.ws.close()
        self._thread.join(timeout=2)
