"""Raster primitives of the visual library: glyph masks, backgrounds, compositing.

Everything works on float32 RGB canvases of shape (H, W, 3) in [0, 255] and alpha masks of
shape (H, W) in [0, 1]; the motion module composes them into frames.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from kuri_customizer.errors import KuriError

if TYPE_CHECKING:
    from PIL.ImageFont import FreeTypeFont

RGB = tuple[int, int, int]
_FONT_LOCK = threading.Lock()


@dataclass(frozen=True)
class Palette:
    """Colours of one animation."""

    name: str
    """Short id used in recipes (``sky``)."""
    words: tuple[str, ...]
    """Colour and mood words that become tags (``blue``, ``cool``)."""
    fg: RGB
    """Icon colour."""
    accent: RGB
    """Second colour for decorations (rings, dots, sweeps)."""
    bg: RGB
    """Dark background colour."""


PALETTES: tuple[Palette, ...] = (
    Palette("sky", ("blue", "sky", "cool"), (90, 190, 255), (220, 245, 255), (8, 18, 38)),
    Palette("mint", ("green", "mint", "fresh"), (70, 225, 160), (200, 255, 230), (6, 30, 24)),
    Palette("sunset", ("orange", "warm", "sunset"), (255, 140, 50), (255, 220, 110), (40, 14, 8)),
    Palette("rose", ("pink", "rose", "warm"), (255, 95, 150), (255, 205, 225), (38, 8, 22)),
    Palette(
        "lemon", ("yellow", "bright", "cheerful"), (255, 214, 40), (255, 255, 200), (30, 26, 6)
    ),
    Palette(
        "violet", ("purple", "violet", "dreamy"), (170, 120, 255), (230, 210, 255), (20, 10, 40)
    ),
    Palette("ice", ("white", "ice", "cool"), (235, 245, 255), (120, 200, 255), (14, 22, 32)),
    Palette("crimson", ("red", "crimson", "urgent"), (240, 50, 60), (255, 190, 160), (36, 6, 8)),
    Palette("teal", ("teal", "cyan", "calm"), (40, 210, 210), (190, 255, 250), (4, 26, 30)),
    Palette("lime", ("lime", "green", "playful"), (170, 240, 60), (240, 255, 190), (16, 30, 6)),
    Palette("amber", ("amber", "gold", "warm"), (255, 185, 40), (255, 120, 40), (32, 20, 4)),
    Palette("ocean", ("blue", "ocean", "deep"), (50, 120, 255), (120, 230, 255), (4, 10, 34)),
    Palette(
        "lavender", ("lavender", "soft", "gentle"), (200, 170, 255), (255, 220, 250), (26, 20, 38)
    ),
    Palette(
        "coral", ("coral", "peach", "friendly"), (255, 120, 100), (255, 230, 160), (36, 14, 14)
    ),
    Palette("neon", ("neon", "magenta", "vivid"), (255, 60, 220), (60, 255, 230), (14, 4, 24)),
    Palette("forest", ("green", "forest", "natural"), (60, 180, 90), (230, 220, 120), (8, 22, 12)),
    Palette("mono", ("white", "monochrome", "clean"), (250, 250, 250), (150, 150, 150), (0, 0, 0)),
    Palette("aqua", ("aqua", "turquoise", "fresh"), (0, 230, 190), (255, 240, 120), (0, 24, 30)),
)
PALETTE_BY_NAME = {p.name: p for p in PALETTES}

BACKGROUNDS: tuple[str, ...] = ("plain", "gradient", "radial", "badge", "ring", "tile", "light")
"""Background styles: dark plain, vertical gradient, radial glow, filled disc behind the icon,
thin ring around it, rounded tile, and a light screen (icon drawn darker)."""
BACKGROUND_WORDS = {
    "plain": ("dark",),
    "gradient": ("gradient", "dark"),
    "radial": ("glow", "dark"),
    "badge": ("badge", "circle"),
    "ring": ("ring", "circle"),
    "tile": ("tile", "rounded"),
    "light": ("pale", "bright"),
}
ICON_SCALE = {
    "plain": 0.62,
    "gradient": 0.62,
    "radial": 0.6,
    "badge": 0.52,
    "ring": 0.5,
    "tile": 0.54,
    "light": 0.62,
}
"""Icon box side as a fraction of the frame side, per background."""


def palette(name: str) -> Palette:
    """The palette called ``name``."""
    try:
        return PALETTE_BY_NAME[name]
    except KeyError:
        raise KuriError(
            f"visual recipe: palette {name!r} unknown; expected one of {', '.join(PALETTE_BY_NAME)}"
        ) from None


def mix(a: RGB, b: RGB, t: float) -> RGB:
    """Linear blend of two colours, ``t`` = 0 gives ``a``."""
    return (
        int(round(a[0] + (b[0] - a[0]) * t)),
        int(round(a[1] + (b[1] - a[1]) * t)),
        int(round(a[2] + (b[2] - a[2]) * t)),
    )


def scheme(pal: Palette, background: str) -> tuple[RGB, RGB, RGB]:
    """(icon, accent, screen) colours for a palette on a background style."""
    if background == "light":
        return (
            mix(pal.fg, (0, 0, 0), 0.35),
            mix(pal.fg, (0, 0, 0), 0.1),
            mix(pal.accent, (255, 255, 255), 0.8),
        )
    if background == "badge":
        return mix(pal.bg, (0, 0, 0), 0.3), pal.accent, pal.bg
    return pal.fg, pal.accent, pal.bg


@lru_cache(maxsize=64)
def _font(path: str, px: int) -> FreeTypeFont:

    return ImageFont.truetype(path, px)


@lru_cache(maxsize=512)
def glyph_mask(font_file: str, codepoint: int, side: int) -> np.ndarray:
    """Alpha mask of one glyph fitted (aspect kept) and centred in a ``side`` square.

    Returns:
        Shape (side, side), float32 in [0, 1]; read-only (cached).

    Raises:
        KuriError: when the font has no such glyph.
    """
    with _FONT_LOCK:  # one FreeType face is shared by every thread
        return _rasterise(font_file, codepoint, side)


def _rasterise(font_file: str, codepoint: int, side: int) -> np.ndarray:

    font = _font(font_file, side)
    ch = chr(codepoint)
    left, top, right, bottom = font.getbbox(ch)
    w, h = right - left, bottom - top
    if w <= 0 or h <= 0:
        raise KuriError(f"visual recipe: glyph U+{codepoint:04X} is not in {font_file}")
    fit = side / max(w, h)
    if abs(fit - 1.0) > 0.02:
        font = _font(font_file, max(4, int(side * fit)))
        left, top, right, bottom = font.getbbox(ch)
        w, h = right - left, bottom - top
    img = Image.new("L", (side, side), 0)
    ImageDraw.Draw(img).text(((side - w) / 2 - left, (side - h) / 2 - top), ch, font=font, fill=255)
    mask = np.asarray(img, dtype=np.float32) / 255.0
    if float(mask.max()) <= 0.0:
        raise KuriError(f"visual recipe: glyph U+{codepoint:04X} renders empty in {font_file}")
    mask.setflags(write=False)
    return mask


@lru_cache(maxsize=128)
def _radius_grid(size: int) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    c = (size - 1) / 2.0
    r = np.sqrt((xx - c) ** 2 + (yy - c) ** 2) / size
    r.setflags(write=False)
    return r


def background(style: str, pal: Palette, size: int) -> np.ndarray:
    """The static screen behind the icon.

    Returns:
        Shape (size, size, 3), float32 RGB in [0, 255].
    """
    if style not in BACKGROUNDS:
        raise KuriError(
            f"visual recipe: background {style!r} unknown; expected one of {', '.join(BACKGROUNDS)}"
        )
    _, accent, screen = scheme(pal, style)
    base: np.ndarray = np.empty((size, size, 3), np.float32)
    base[:] = screen
    r = _radius_grid(size)
    if style == "gradient":
        top = np.array(mix(screen, pal.fg, 0.28), np.float32)
        ramp = np.linspace(1.0, 0.0, size, dtype=np.float32)[:, None, None]
        base = base + (top - base) * ramp
    elif style == "radial":
        glow = np.array(mix(screen, pal.fg, 0.35), np.float32)
        w = np.clip(1.0 - r / 0.55, 0.0, 1.0)[..., None] ** 2
        base = base + (glow - base) * w
    elif style == "badge":
        disc = np.clip((0.42 - r) * size + 0.5, 0.0, 1.0)[..., None]
        base = base + (np.array(pal.fg, np.float32) - base) * disc
    elif style == "ring":
        ring = np.clip(1.5 - np.abs(r - 0.44) * size, 0.0, 1.0)[..., None]
        base = base + (np.array(accent, np.float32) - base) * ring * 0.8
    elif style == "tile":
        yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
        q = np.maximum(np.abs(xx - 0.5) - 0.3, 0) ** 2 + np.maximum(np.abs(yy - 0.5) - 0.3, 0) ** 2
        inside = np.clip((0.12 - np.sqrt(q)) * size + 0.5, 0.0, 1.0)[..., None]
        tile = np.array(mix(screen, pal.fg, 0.22), np.float32)
        base = base + (tile - base) * inside
    return base


def blend(
    canvas: np.ndarray, alpha: np.ndarray, color: RGB | np.ndarray, opacity: float = 1.0
) -> None:
    """Paint ``color`` over ``canvas`` (H, W, 3) through ``alpha`` (H, W), in place."""
    if opacity <= 0.0:
        return
    a = alpha if opacity >= 1.0 else alpha * np.float32(opacity)
    col = np.asarray(color, np.float32)
    canvas += (col - canvas) * a[..., None]


def place(
    mask: np.ndarray,
    size: int,
    *,
    cx: float,
    cy: float,
    sx: float = 1.0,
    sy: float = 1.0,
    angle: float = 0.0,
    pivot: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """Warp a square glyph mask into a (size, size) frame.

    Args:
        mask: shape (S, S) glyph alpha.
        size: output side in pixels.
        cx, cy: where the mask centre lands, pixels.
        sx, sy: scale of the mask's side relative to its own size.
        angle: clockwise rotation in degrees, about the mask centre offset by ``pivot``.
        pivot: rotation centre relative to the mask centre, in output pixels.

    Returns:
        Shape (size, size), float32 alpha.
    """
    import cv2

    s = mask.shape[0]
    th = np.deg2rad(angle)
    c, si = np.cos(th), np.sin(th)
    # dest = P + R (S (src - c_src) - pivot) + (cx, cy) with P = pivot
    a11, a12, a21, a22 = c * sx, -si * sy, si * sx, c * sy
    px, py = pivot
    tx = cx + px - (c * px - si * py) - (a11 * s / 2 + a12 * s / 2)
    ty = cy + py - (si * px + c * py) - (a21 * s / 2 + a22 * s / 2)
    mat = np.array([[a11, a12, tx], [a21, a22, ty]], np.float32)
    return cv2.warpAffine(mask, mat, (size, size), flags=cv2.INTER_LINEAR, borderValue=0.0)


def disc(size: int, cx: float, cy: float, radius: float) -> np.ndarray:
    """Anti-aliased filled disc alpha, shape (size, size)."""
    lo_x, hi_x = max(0, int(cx - radius - 2)), min(size, int(cx + radius + 3))
    lo_y, hi_y = max(0, int(cy - radius - 2)), min(size, int(cy + radius + 3))
    out = np.zeros((size, size), np.float32)
    if lo_x >= hi_x or lo_y >= hi_y:
        return out
    yy, xx = np.mgrid[lo_y:hi_y, lo_x:hi_x].astype(np.float32)
    d = np.sqrt((xx - cx) ** 2 + (yy - cy) ** 2)
    out[lo_y:hi_y, lo_x:hi_x] = np.clip(radius - d + 0.5, 0.0, 1.0)
    return out


@lru_cache(maxsize=32)
def _polar(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(distance from the frame centre in px, clockwise angle from 12 o'clock in degrees)."""
    c = (size - 1) / 2.0
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    d = np.sqrt((xx - c) ** 2 + (yy - c) ** 2)
    ang = np.degrees(np.arctan2(xx - c, -(yy - c))).astype(np.float32)
    d.setflags(write=False)
    ang.setflags(write=False)
    return d, ang


@lru_cache(maxsize=32)
def diagonal(size: int) -> np.ndarray:
    """x + y pixel coordinates, shape (size, size), float32 (for diagonal bands)."""
    yy, xx = np.mgrid[0:size, 0:size]
    out = (xx + yy).astype(np.float32)
    out.setflags(write=False)
    return out


def ring(
    size: int, radius: float, width: float, *, start: float = 0.0, extent: float = 360.0
) -> np.ndarray:
    """Anti-aliased ring or arc around the frame centre, alpha shape (size, size);
    angles clockwise from 12 o'clock, degrees."""
    d, ang = _polar(size)
    a = np.clip(width / 2 - np.abs(d - radius) + 0.5, 0.0, 1.0)
    if extent < 360.0:
        rel = (ang - start) % 360.0
        a = a * np.clip((extent - rel) * radius * 0.0175 + 0.5, 0.0, 1.0)
    return a


def sector(size: int, angle: float, width: float) -> np.ndarray:
    """A radar-sweep wedge about the frame centre, alpha shape (size, size): full at ``angle``,
    fading over ``width`` degrees behind it."""
    d, ang = _polar(size)
    behind = (angle - ang) % 360.0
    fade = np.clip(1.0 - behind / width, 0.0, 1.0) ** 1.5
    return fade * np.clip(0.47 * size - d, 0.0, 1.0)


def to_uint8(canvas: np.ndarray) -> np.ndarray:
    """Round and clip a float canvas to uint8, shape kept."""
    return np.clip(canvas + 0.5, 0, 255).astype(np.uint8)
