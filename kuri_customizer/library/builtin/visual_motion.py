"""Motions of the visual library: how an icon moves over one loop of its animation.

Each motion is a function ``draw(ctx, t)`` that paints one frame at loop phase ``t`` in
[0, 1) onto ``ctx.canvas`` (a fresh float copy of the background). ``MOTIONS`` maps a
motion's recipe name to its function, its tag words and the signals it suits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kuri_customizer.library.builtin.visual_render import (
    RGB,
    blend,
    diagonal,
    disc,
    mix,
    place,
    ring,
    sector,
)

TAU = 2.0 * math.pi
SUPERSAMPLE = 1.25
"""Glyph masks are rasterised this much larger than drawn, so scale-ups stay sharp."""


@dataclass
class FrameContext:
    """What a motion needs to draw one frame."""

    size: int
    """Frame side, pixels."""
    mask: np.ndarray
    """Glyph alpha, shape (S, S), rasterised at ``SUPERSAMPLE`` × the icon side."""
    side: float
    """Icon box side at scale 1, pixels."""
    icon: RGB
    """Icon colour."""
    accent: RGB
    """Decoration colour."""
    screen: RGB
    """Background base colour (for fades and dim layers)."""
    canvas: np.ndarray
    """Shape (size, size, 3) float32, the frame being painted."""

    def draw_icon(
        self,
        *,
        s: float = 1.0,
        sx: float = 1.0,
        sy: float = 1.0,
        angle: float = 0.0,
        dx: float = 0.0,
        dy: float = 0.0,
        opacity: float = 1.0,
        color: RGB | None = None,
        pivot: tuple[float, float] = (0.0, 0.0),
    ) -> np.ndarray:
        """Paint the icon transformed; ``dx``/``dy``/``pivot`` in units of the icon side.

        Returns:
            The warped alpha, shape (size, size).
        """
        k = s / SUPERSAMPLE
        c = self.size / 2.0
        alpha = place(
            self.mask,
            self.size,
            cx=c + dx * self.side,
            cy=c + dy * self.side,
            sx=k * sx,
            sy=k * sy,
            angle=angle,
            pivot=(pivot[0] * self.side, pivot[1] * self.side),
        )
        blend(self.canvas, alpha, self.icon if color is None else color, opacity)
        return alpha

    def dot(
        self, x: float, y: float, r: float, *, color: RGB | None = None, opacity: float = 1.0
    ) -> None:
        """A disc at (x, y) of radius r, all in fractions of the frame side."""
        n = self.size
        blend(
            self.canvas,
            disc(n, x * n, y * n, max(0.6, r * n)),
            self.accent if color is None else color,
            opacity,
        )


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


def _ease_out_back(x: float) -> float:
    x = min(1.0, max(0.0, x))
    c1 = 1.70158
    return 1.0 + (c1 + 1.0) * (x - 1.0) ** 3 + c1 * (x - 1.0) ** 2


def _bump(t: float, at: float, width: float) -> float:
    d = (t - at + 0.5) % 1.0 - 0.5
    return math.exp(-0.5 * (d / width) ** 2)


def pulse(ctx: FrameContext, t: float) -> None:
    """Scale swells and shrinks once per loop."""
    ctx.draw_icon(s=1.0 + 0.2 * math.cos(TAU * t))


def heartbeat(ctx: FrameContext, t: float) -> None:
    """Two quick beats (lub-dub), then rest."""
    ctx.draw_icon(s=1.0 + 0.22 * _bump(t, 0.0, 0.045) + 0.14 * _bump(t, 0.18, 0.045))


def breathe(ctx: FrameContext, t: float) -> None:
    """Slow fade and swell, like breathing."""
    w = 0.5 - 0.5 * math.cos(TAU * t)
    ctx.draw_icon(s=0.84 + 0.16 * w, opacity=0.3 + 0.7 * w)


def glow(ctx: FrameContext, t: float) -> None:
    """Steady icon in a pulsing halo."""
    w = 0.5 - 0.5 * math.cos(TAU * t)
    for k, rad in enumerate((0.5, 0.42, 0.34)):
        ctx.dot(0.5, 0.5, rad * (0.8 + 0.2 * w), opacity=(0.08 + 0.1 * w) * (k + 1) / 2)
    ctx.draw_icon()


def blink(ctx: FrameContext, t: float) -> None:
    """On, briefly off, on again."""
    on = _smooth(abs(t - 0.5) * 12.0 - 1.5)
    ctx.draw_icon(opacity=0.12 + 0.88 * on)


def spin(ctx: FrameContext, t: float) -> None:
    """One full turn per loop."""
    ctx.draw_icon(angle=360.0 * t)


def flip(ctx: FrameContext, t: float) -> None:
    """Turns around its vertical axis like a coin (back side in the accent colour)."""
    c = math.cos(TAU * (t + 0.08))
    ctx.draw_icon(sx=max(0.04, abs(c)), color=None if c >= 0 else mix(ctx.icon, ctx.accent, 0.6))


def rock(ctx: FrameContext, t: float) -> None:
    """Tilts left and right."""
    ctx.draw_icon(angle=16.0 * math.cos(TAU * t))


def swing(ctx: FrameContext, t: float) -> None:
    """Swings from a pivot above it, like a bell."""
    ctx.draw_icon(
        angle=24.0 * math.cos(TAU * t) * (0.7 + 0.3 * math.cos(TAU * t)),
        pivot=(0.0, -0.55),
        dy=0.05,
    )


def shake(ctx: FrameContext, t: float) -> None:
    """A burst of side-to-side shaking mid-loop."""
    env = math.sin(math.pi * min(1.0, t / 0.6)) if t < 0.6 else 0.0
    ctx.draw_icon(
        dx=0.1 * env * math.sin(TAU * 5.0 * t), angle=-5.0 * env * math.sin(TAU * 5.0 * t)
    )


def jelly(ctx: FrameContext, t: float) -> None:
    """Squashes and stretches."""
    w = math.cos(TAU * t)
    ctx.draw_icon(sx=1.0 + 0.14 * w, sy=1.0 - 0.14 * w)


def tada(ctx: FrameContext, t: float) -> None:
    """Grows and wiggles, then rests."""
    if t < 0.6:
        u = t / 0.6
        ctx.draw_icon(
            s=1.0 + 0.15 * math.sin(math.pi * u),
            angle=9.0 * math.sin(TAU * 4.0 * u) * math.sin(math.pi * u),
        )
    else:
        ctx.draw_icon()


def _shadow(ctx: FrameContext, lift: float) -> None:
    n = ctx.size
    a = disc(n, n / 2.0, n / 2.0 + ctx.side * 0.62, ctx.side * (0.34 - 0.12 * lift))
    a[: int(n / 2.0 + ctx.side * 0.56)] = 0.0
    blend(ctx.canvas, a, (0, 0, 0), 0.35 * (1.0 - 0.5 * lift))


def bounce(ctx: FrameContext, t: float) -> None:
    """Jumps and lands with a squash over its shadow."""
    h = abs(math.sin(math.pi * t))
    squash = max(0.0, 0.15 - h) / 0.15
    _shadow(ctx, h)
    ctx.draw_icon(dy=-0.32 * h + 0.05 * squash, sx=1.0 + 0.12 * squash, sy=1.0 - 0.12 * squash)


def drop(ctx: FrameContext, t: float) -> None:
    """Falls in from above and bounces to rest."""
    if t < 0.3:
        y = -1.3 * (1.0 - (t / 0.3) ** 2)
    elif t < 0.5:
        y = -0.25 * math.sin(math.pi * (t - 0.3) / 0.2)
    elif t < 0.62:
        y = -0.08 * math.sin(math.pi * (t - 0.5) / 0.12)
    else:
        y = 0.0
    ctx.draw_icon(dy=y)


def float_(ctx: FrameContext, t: float) -> None:
    """Hovers up and down over its shadow."""
    h = 0.5 - 0.5 * math.cos(TAU * t)
    _shadow(ctx, h)
    ctx.draw_icon(dy=-0.12 * h)


def zoom(ctx: FrameContext, t: float) -> None:
    """Grows in from small, holds, shrinks away."""
    if t < 0.4:
        s = 0.15 + 0.85 * _ease_out_back(t / 0.4)
    elif t < 0.85:
        s = 1.0
    else:
        s = 1.0 - 0.85 * _smooth((t - 0.85) / 0.15)
    ctx.draw_icon(s=s, opacity=min(1.0, 0.3 + 2.0 * s))


def slide(ctx: FrameContext, t: float) -> None:
    """Slides in from the left, holds, leaves to the right."""
    span = 0.5 + 0.5 * ctx.size / ctx.side
    if t < 0.35:
        x = -span * (1.0 - _ease_out_back(t / 0.35))
    elif t < 0.8:
        x = 0.0
    else:
        x = span * _smooth((t - 0.8) / 0.2)
    ctx.draw_icon(dx=x)


def peek(ctx: FrameContext, t: float) -> None:
    """Rises from behind a horizon line, looks, sinks back."""
    u = _smooth(t / 0.3) if t < 0.7 else 1.0 - _smooth((t - 0.7) / 0.3)
    alpha = ctx.draw_icon(dy=0.95 * (1.0 - u), opacity=0.0)
    horizon = int(ctx.size / 2 + ctx.side * 0.55)
    alpha[horizon:] = 0.0
    blend(ctx.canvas, alpha, ctx.icon)
    ctx.canvas[horizon : horizon + max(1, ctx.size // 64)] = ctx.accent


def fill(ctx: FrameContext, t: float) -> None:
    """Fills with colour from the bottom up."""
    level = _smooth(t / 0.75)
    alpha = ctx.draw_icon(opacity=0.28)
    n = ctx.size
    top = n / 2 - ctx.side * 0.5
    cut = top + ctx.side * (1.0 - level)
    rows = np.clip(np.arange(n, dtype=np.float32) - cut + 0.5, 0.0, 1.0)
    blend(ctx.canvas, alpha * rows[:, None], ctx.icon)


def shine(ctx: FrameContext, t: float) -> None:
    """A highlight sweeps diagonally across the icon."""
    alpha = ctx.draw_icon(color=mix(ctx.icon, ctx.screen, 0.25))
    n = ctx.size
    pos = (-0.3 + 1.6 * t) * 2.0 * n
    band = np.clip(1.0 - np.abs(diagonal(n) - pos) / (0.16 * n), 0.0, 1.0)
    blend(ctx.canvas, alpha * band, ctx.accent)


def orbit(ctx: FrameContext, t: float) -> None:
    """A dot with a trail circles the icon."""
    ctx.draw_icon(s=0.85)
    for k in range(5):
        a = TAU * (t - 0.035 * k)
        ctx.dot(
            0.5 + 0.4 * math.sin(a),
            0.5 - 0.4 * math.cos(a),
            0.045 * (1.0 - 0.15 * k),
            opacity=1.0 - 0.2 * k,
        )


def ripple(ctx: FrameContext, t: float) -> None:
    """Rings spread out from behind the icon."""
    n = ctx.size
    for k in range(2):
        u = (t + 0.5 * k) % 1.0
        blend(
            ctx.canvas,
            ring(n, n * (0.22 + 0.27 * u), max(1.0, n * 0.03 * (1.0 - u))),
            ctx.accent,
            1.0 - u,
        )
    ctx.draw_icon(s=0.8)


def radar(ctx: FrameContext, t: float) -> None:
    """A sweep turns behind the icon inside range rings."""
    n = ctx.size
    blend(ctx.canvas, sector(n, 360.0 * t, 100.0), ctx.accent, 0.45)
    blend(ctx.canvas, ring(n, n * 0.46, max(1.0, n * 0.015)), ctx.accent, 0.6)
    blend(ctx.canvas, ring(n, n * 0.3, max(1.0, n * 0.01)), ctx.accent, 0.3)
    ctx.draw_icon(s=0.75)


def progress(ctx: FrameContext, t: float) -> None:
    """A ring fills around the icon."""
    n = ctx.size
    blend(ctx.canvas, ring(n, n * 0.43, n * 0.045), ctx.accent, 0.2)
    blend(
        ctx.canvas,
        ring(n, n * 0.43, n * 0.045, extent=max(1.0, 360.0 * _smooth(t / 0.9))),
        ctx.accent,
    )
    ctx.draw_icon(s=0.72)


def spinner(ctx: FrameContext, t: float) -> None:
    """A loading arc turns around the icon."""
    n = ctx.size
    blend(ctx.canvas, ring(n, n * 0.44, n * 0.03, start=360.0 * t, extent=90.0), ctx.accent)
    ctx.draw_icon(s=0.8)


def dash(ctx: FrameContext, t: float) -> None:
    """A ring of dots with one lit dot moving round."""
    for k in range(10):
        a = TAU * (k / 10.0 + t / 10.0)
        ctx.dot(
            0.5 + 0.43 * math.sin(a),
            0.5 - 0.43 * math.cos(a),
            0.025,
            opacity=0.35 + 0.65 * ((k + 10 * t) % 10.0 < 1.0),
        )
    ctx.draw_icon(s=0.72)


def typing(ctx: FrameContext, t: float) -> None:
    """Three dots bounce in turn below the icon."""
    ctx.draw_icon(s=0.78, dy=-0.16)
    for k in range(3):
        h = max(0.0, math.sin(TAU * (t - 0.15 * k)))
        ctx.dot(0.36 + 0.14 * k, 0.84 - 0.035 * h, 0.04, opacity=0.35 + 0.65 * h)


def sparkle(ctx: FrameContext, t: float) -> None:
    """Sparkles twinkle around the icon."""
    ctx.draw_icon(s=0.85)
    spots = ((0.18, 0.2), (0.83, 0.27), (0.8, 0.82), (0.2, 0.76), (0.5, 0.1))
    for k, (x, y) in enumerate(spots):
        w = max(0.0, math.sin(TAU * (t + 0.23 * k)))
        if w > 0.05:
            ctx.dot(x, y, 0.012 + 0.028 * w, opacity=w)
            ctx.dot(x, y, 0.008, color=(255, 255, 255), opacity=w)


def bubbles(ctx: FrameContext, t: float) -> None:
    """Bubbles rise from the icon, like a sleeper's."""
    ctx.draw_icon(s=0.82, dy=0.08, dx=-0.08)
    for k in range(3):
        u = (t + k / 3.0) % 1.0
        ctx.dot(
            0.64 + 0.1 * u + 0.03 * math.sin(TAU * u * 2),
            0.38 - 0.3 * u,
            0.015 + 0.035 * u,
            opacity=math.sin(math.pi * u),
        )


def badge(ctx: FrameContext, t: float) -> None:
    """A notification dot pops in at the corner and pulses."""
    ctx.draw_icon(s=0.88, dy=0.04)
    pop = _ease_out_back((t - 0.1) / 0.2) if t > 0.1 else 0.0
    beat = 1.0 + 0.12 * math.sin(TAU * 2.0 * t) * (t > 0.3)
    ctx.dot(0.76, 0.24, 0.095 * pop * beat, color=(235, 45, 55))
    ctx.dot(0.76, 0.24, 0.04 * pop * beat, color=(255, 235, 235))


def scan(ctx: FrameContext, t: float) -> None:
    """A scan line sweeps up and down, lighting the icon."""
    n = ctx.size
    u = 0.5 - 0.5 * math.cos(TAU * t)
    alpha = ctx.draw_icon(opacity=0.35)
    line = (0.12 + 0.76 * u) * n
    rows = np.clip(line - np.arange(n, dtype=np.float32) + 0.5, 0.0, 1.0)
    blend(ctx.canvas, alpha * rows[:, None], ctx.icon)
    band = np.clip(1.5 - np.abs(np.arange(n, dtype=np.float32) - line), 0.0, 1.0)
    ctx.canvas += (np.asarray(ctx.accent, np.float32) - ctx.canvas) * (band[:, None, None] * 0.9)


@dataclass(frozen=True)
class Motion:
    """A motion's renderer and the words it contributes."""

    draw: Callable[[FrameContext, float], None]
    """Paints one frame at loop phase t."""
    words: tuple[str, ...]
    """Tag words (the first is the motion's display word)."""
    moods: tuple[str, ...]
    """Mood words."""
    signals: tuple[str, ...]
    """Signals the motion suits (used to pick motions for curated icons)."""
    decorated: bool = False
    """Draws rings, sweeps or dots around the icon (then no ring/badge background)."""
    poster: float = 0.25
    """Loop phase at which one frame shows the motion best (icon fully in view)."""


MOTIONS: dict[str, Motion] = {
    "pulse": Motion(pulse, ("pulse", "pulsing"), ("lively",), ("idle", "has_info"), poster=0.0),
    "heartbeat": Motion(
        heartbeat, ("heartbeat", "beat"), ("alive", "happy"), ("has_item",), poster=0.0
    ),
    "breathe": Motion(
        breathe, ("breathe", "breathing", "fade"), ("calm", "gentle"), ("idle",), poster=0.5
    ),
    "glow": Motion(glow, ("glow", "halo"), ("calm", "warm"), ("idle", "has_info")),
    "blink": Motion(blink, ("blink", "flash"), ("attention",), ("has_info",), poster=0.0),
    "spin": Motion(spin, ("spin", "rotate"), ("busy",), ("searching",), poster=0.0),
    "flip": Motion(flip, ("flip", "turn"), ("playful",), ("has_item",), poster=0.92),
    "rock": Motion(rock, ("rock", "wobble", "tilt"), ("gentle", "playful"), ("idle", "searching")),
    "swing": Motion(swing, ("swing", "ring", "sway"), ("attention",), ("has_info", "idle")),
    "shake": Motion(shake, ("shake", "jiggle"), ("urgent", "excited"), ("has_info", "searching")),
    "jelly": Motion(jelly, ("jelly", "squish", "stretch"), ("playful", "funny"), ("has_item",)),
    "tada": Motion(
        tada, ("tada", "celebrate"), ("happy", "proud"), ("has_item", "has_info"), poster=0.9
    ),
    "bounce": Motion(bounce, ("bounce", "jump"), ("happy", "playful"), ("has_item",), poster=0.5),
    "drop": Motion(drop, ("drop", "arrive", "land"), ("surprise",), ("has_item",), poster=0.8),
    "float": Motion(float_, ("float", "hover", "drift"), ("calm", "dreamy"), ("idle",), poster=0.5),
    "zoom": Motion(
        zoom, ("zoom", "appear", "grow"), ("surprise",), ("has_item", "searching"), poster=0.6
    ),
    "slide": Motion(slide, ("slide", "move", "pass"), ("busy",), ("searching",), poster=0.55),
    "peek": Motion(
        peek, ("peek", "rise", "emerge"), ("curious", "shy"), ("searching",), poster=0.5
    ),
    "fill": Motion(
        fill, ("fill", "charge", "level"), ("progress", "done"), ("has_item", "idle"), poster=0.9
    ),
    "shine": Motion(
        shine, ("shine", "shimmer", "gleam"), ("bright", "new"), ("has_item", "idle"), poster=0.5
    ),
    "orbit": Motion(orbit, ("orbit", "circling"), ("curious",), ("searching",), decorated=True),
    "ripple": Motion(
        ripple,
        ("ripple", "waves", "signal"),
        ("attention",),
        ("searching", "has_info"),
        decorated=True,
    ),
    "radar": Motion(
        radar, ("radar", "sweep", "scan"), ("curious", "focused"), ("searching",), decorated=True
    ),
    "progress": Motion(
        progress,
        ("progress", "loading", "ring"),
        ("patient",),
        ("idle", "has_item"),
        decorated=True,
        poster=0.8,
    ),
    "spinner": Motion(
        spinner, ("spinner", "loading", "busy"), ("patient",), ("idle", "searching"), decorated=True
    ),
    "dash": Motion(
        dash, ("dots", "ring", "loading"), ("patient",), ("idle", "searching"), decorated=True
    ),
    "typing": Motion(
        typing, ("typing", "dots", "thinking"), ("curious",), ("has_info",), decorated=True
    ),
    "sparkle": Motion(
        sparkle, ("sparkle", "twinkle", "shine"), ("happy", "magic"), ("has_item",), decorated=True
    ),
    "bubbles": Motion(
        bubbles, ("bubbles", "sleepy", "dream"), ("calm", "sleepy"), ("idle",), decorated=True
    ),
    "badge": Motion(
        badge, ("notification", "badge", "notify"), ("attention",), ("has_info",), poster=0.5
    ),
    "scan": Motion(
        scan, ("scan", "scanner", "sweep"), ("focused", "curious"), ("searching",), poster=0.5
    ),
}
"""Motion name → Motion, in a fixed order (recipes refer to names)."""
MOTION_NAMES: tuple[str, ...] = tuple(MOTIONS)
