"""Encodings the page needs: small thumbnails and sounds as data URIs, HTML snippets.

No signal processing lives here: sounds are only converted to 16-bit PCM WAV for the browser.
"""

from __future__ import annotations

import base64
import html
import io
import threading
import wave
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image

from kuri_customizer.library.records import AuditoryData

THUMB_PX = 96
"""Edge of the thumbnails sent to the page, pixels."""

_lock = threading.Lock()


def _png_size(head: bytes) -> tuple[int, int] | None:
    """Width and height from a PNG file's first 24 bytes (its IHDR chunk), or None."""
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


@lru_cache(maxsize=4096)
def _thumbnail_uri_cached(path: str, mtime: float, px: int) -> str:
    # A PNG that already fits goes as it is (the library's thumbnails are 128 × 96): decoding
    # and re-encoding it cost about 2 ms a tile, most of a new gallery's server time.
    data = Path(path).read_bytes()
    size = _png_size(data[:24])
    if size is not None and max(size) <= px:
        return "data:image/png;base64," + base64.b64encode(data).decode("ascii")

    with Image.open(io.BytesIO(data)) as src:
        img = src.convert("RGB")
    img.thumbnail((px, px))
    buf = io.BytesIO()
    img.save(buf, format="JPEG", quality=80)
    return "data:image/jpeg;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def thumbnail_uri(path: Path, *, px: int = THUMB_PX) -> str:
    """A data URI of the PNG at ``path``: as it is when it fits ``px`` × ``px``, else a JPEG
    of it shrunk to fit (cached)."""
    try:
        mtime = path.stat().st_mtime
    except OSError:
        return ""
    with _lock:
        return _thumbnail_uri_cached(str(path), mtime, px)


def wav_bytes(sound: AuditoryData) -> bytes:
    """``sound`` as a mono 16-bit PCM WAV file."""
    pcm = np.clip(np.asarray(sound.waveform, dtype=np.float32), -1.0, 1.0)
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(sound.sample_rate))
        w.writeframes((pcm * 32767.0).astype("<i2").tobytes())
    return buf.getvalue()


def audio_html(sound: AuditoryData, *, ref: str, play_id: int) -> str:
    """An ``<audio autoplay>`` element holding ``sound`` as a WAV data URI.

    ``play_id`` makes every playback a new element, so the browser starts it again.
    """
    uri = "data:audio/wav;base64," + base64.b64encode(wav_bytes(sound)).decode("ascii")
    return (
        f'<audio id="kuri-audio-{play_id}" class="kuri-audio" autoplay controls '
        f'data-ref="{html.escape(ref)}" data-duration="{sound.duration_s:.4f}" '
        f'style="width:100%;height:32px" src="{uri}"></audio>'
    )


def option_icon_html(uri: str, *, ref: str) -> str:
    """The image shown at the left of an option button (``data-ref`` names the behavior)."""
    return (
        f'<img src="{uri}" data-ref="{html.escape(ref)}" alt="" '
        'style="position:absolute;top:50%;left:-0.35em;transform:translateY(-50%);'
        'height:1.9em;width:1.9em;object-fit:cover;border-radius:4px"/>'
    )


GALLERY_PX = (128, 96)
"""Width and height of a gallery preview, CSS pixels (the thumbnails' own size)."""

_GALLERY_CSS = (
    "<style>"
    ".mantine-Button-root:has(img.kuri-preview){height:auto!important;padding:6px 10px}"
    ".mantine-Button-root:has(img.kuri-preview) .mantine-Button-inner{justify-content:flex-start}"
    ".mantine-Button-root:has(img.kuri-preview) .mantine-Button-label{white-space:normal;"
    "text-align:left;line-height:1.3;overflow:visible}"
    ".mantine-Button-section div:has(>img.kuri-preview){width:auto!important;height:auto!important}"
    "</style>"
)
"""viser's buttons are 2 em high with a 1 em icon; this lets a button that holds a gallery
preview grow around it (viser has no image button: the preview rides in its icon slot)."""


def gallery_icon_html(uri: str, *, ref: str, css: bool = True) -> str:
    """A large preview (:data:`GALLERY_PX`) for the icon slot of a gallery button, with (when
    ``css``: the first tile of a list is enough, the rule is page-wide) the style that makes
    room for it; ``data-ref`` names the behavior."""
    w, h = GALLERY_PX
    return (
        f'{_GALLERY_CSS if css else ""}<img class="kuri-preview" src="{uri}" data-ref="{html.escape(ref)}" '
        f'alt="" style="display:block;width:{w}px;height:{h}px;object-fit:contain;'
        'background:#111;border-radius:6px"/>'
    )


def card_html(uri: str, *, title: str, subtitle: str = "", ref: str = "") -> str:
    """A larger preview card: thumbnail, title and a muted subtitle."""
    img = (
        f'<img src="{uri}" data-ref="{html.escape(ref)}" alt="" '
        'style="width:128px;height:96px;object-fit:contain;background:#111;'
        'border-radius:6px;flex:none"/>'
        if uri
        else ""
    )
    return (
        '<div style="display:flex;gap:10px;align-items:center;padding:2px 12px 6px">'
        f"{img}<div><div style='font-weight:600'>{html.escape(title)}</div>"
        f"<div style='opacity:.7;font-size:.85em'>{html.escape(subtitle)}</div></div></div>"
    )


def screen_placeholder(px: int = 64) -> np.ndarray:
    """A dark screen image, shape (px, px, 3) uint8."""
    img = np.full((px, px, 3), 18, dtype=np.uint8)
    return img
