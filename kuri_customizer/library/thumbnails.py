"""Small PNG summaries of behaviors (128 × 96 px), drawn with numpy and Pillow only.

- visual: the animation's most representative frame (closest to the mean frame), letterboxed;
- auditory: a log-frequency spectrogram (numpy STFT, dB, built-in colormap);
- kinetic: pan, tilt and eyelids over time, coloured lines with a small legend.
"""

from __future__ import annotations

import inspect
import io
import re
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from kuri_customizer import paths
from kuri_customizer.library.records import (
    AuditoryData,
    Behavior,
    BehaviorData,
    KineticData,
    VisualData,
)
from kuri_customizer.names import BUILTIN, Modality

WIDTH, HEIGHT = 128, 96
STYLE = "1"
"""Bump when the drawing changes: builtin thumbnails are then rendered again."""
_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")

# (pan, tilt, eyelids) line colours and the y range of the joint plot (radians).
JOINT_COLORS = ((31, 119, 180), (230, 120, 20), (44, 160, 44))
JOINT_LEGEND = ("pan", "tilt", "lids")
Y_RANGE = (-0.95, 0.8)

# Anchor colours of a perceptually ordered colormap (dark blue → teal → yellow, like viridis).
_CMAP_ANCHORS = np.array(
    [(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=np.float64
)
_LUT = np.stack(
    [np.interp(np.linspace(0, 4, 256), np.arange(5), _CMAP_ANCHORS[:, c]) for c in range(3)], axis=1
).astype(np.uint8)


def builtin_folder(data_dir: Path, modality: Modality, version: str) -> Path:
    """``cache/thumbnails/builtin/<modality>-<version>-t<STYLE>/``."""
    name = f"{modality.value}-{_SAFE.sub('_', version)}-t{STYLE}"
    return paths.cache_dir(data_dir) / "thumbnails" / BUILTIN / name


def thumbnail_path(data_dir: Path, b: Behavior, version: str) -> Path:
    """Where the thumbnail of ``b`` lives (builtin: per source version; imported: per content)."""
    if b.ref.is_builtin:
        return builtin_folder(data_dir, b.modality, version) / f"{b.ref.id}.png"
    folder = paths.cache_dir(data_dir) / "thumbnails" / b.ref.collection / b.modality.value
    return folder / f"{b.ref.id}-{_SAFE.sub('_', version)[:16]}.png"


def data_for_thumbnail(source: Any, recipe: dict) -> Any:
    """What a thumbnail needs from a builtin source, as cheaply as it offers it.

    A source's ``representative_frame(recipe)`` (one (H, W, 3) frame) wins; a visual source
    whose ``load`` takes ``n_frames``/``size`` renders 3 small frames; else the full data.
    """
    frame_fn = getattr(source, "representative_frame", None)
    if callable(frame_fn):
        return np.asarray(frame_fn(recipe))
    if source.modality is Modality.VISUAL:
        params = inspect.signature(source.load).parameters
        if "n_frames" in params and "size" in params:
            return source.load(recipe, size=HEIGHT, n_frames=3)
    return source.load(recipe)


def write_thumbnail(path: Path, modality: Modality, data: Any) -> Path:
    """Render ``data`` (BehaviorData, or one (H, W, 3) frame for visual) and write it atomically."""
    png = render_png(modality, data)
    paths.atomic_write_bytes(path, png)
    return path


def render_png(modality: Modality, data: BehaviorData | np.ndarray) -> bytes:
    """PNG bytes of the thumbnail of ``data``."""
    if modality is Modality.VISUAL:
        img = visual_thumbnail(data.frames if isinstance(data, VisualData) else np.asarray(data))
    elif modality is Modality.AUDITORY:
        assert isinstance(data, AuditoryData)
        img = auditory_thumbnail(data.waveform, data.sample_rate)
    else:
        assert isinstance(data, KineticData)
        img = kinetic_thumbnail(data.trajectory, data.t)

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", optimize=False, compress_level=3)
    return buf.getvalue()


def representative_index(frames: np.ndarray) -> int:
    """Index of the frame closest to the mean frame of ``frames`` (T, H, W, 3)."""
    if len(frames) <= 1:
        return 0
    small = frames[:, ::4, ::4].astype(np.float32)
    mean = small.mean(axis=0)
    return int(np.argmin(((small - mean) ** 2).reshape(len(frames), -1).mean(axis=1)))


def visual_thumbnail(frames: np.ndarray) -> np.ndarray:
    """(96, 128, 3) uint8: the representative frame, fitted and centred on its corner colour.

    Args:
        frames: (T, H, W, 3) uint8 animation, or one (H, W, 3) frame.
    """

    frames = np.asarray(frames)
    frame = frames if frames.ndim == 3 else frames[representative_index(frames)]
    h, w = frame.shape[:2]
    scale = min(WIDTH / w, HEIGHT / h)
    nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
    img = Image.fromarray(np.ascontiguousarray(frame[..., :3]).astype(np.uint8)).resize(
        (nw, nh), Image.Resampling.LANCZOS
    )
    corner = frame[0, 0, :3].astype(np.uint8)
    canvas = np.empty((HEIGHT, WIDTH, 3), np.uint8)
    canvas[:] = corner
    y0, x0 = (HEIGHT - nh) // 2, (WIDTH - nw) // 2
    canvas[y0 : y0 + nh, x0 : x0 + nw] = np.asarray(img)
    return canvas


def spectrogram_db(
    waveform: np.ndarray, sample_rate: int, *, columns: int = WIDTH, rows: int = HEIGHT
) -> np.ndarray:
    """(rows, columns) dB magnitudes on a log-frequency axis (row 0 = highest frequency).

    Args:
        waveform: (N,) float samples.
        sample_rate: samples per second.
    """
    x = np.asarray(waveform, dtype=np.float32).ravel()
    n_fft = 512 if sample_rate >= 16000 else 256
    if len(x) < n_fft:
        x = np.pad(x, (0, n_fft - len(x)))
    hop = max(1, (len(x) - n_fft) // max(1, columns - 1))
    starts = np.arange(0, len(x) - n_fft + 1, hop)[:columns]
    idx = starts[:, None] + np.arange(n_fft)[None, :]
    spec = np.abs(
        np.fft.rfft(x[idx] * np.hanning(n_fft).astype(np.float32), axis=1)
    )  # (cols, bins)
    freqs = np.fft.rfftfreq(n_fft, 1.0 / sample_rate)
    f_lo, f_hi = 60.0, min(sample_rate / 2.0, 11025.0)
    edges = np.geomspace(f_lo, f_hi, rows + 1)
    bin_of = np.clip(np.searchsorted(freqs, 0.5 * (edges[:-1] + edges[1:])), 0, len(freqs) - 1)
    mag = spec[:, bin_of].T[::-1]  # (rows, cols), high frequencies on top
    db = 20.0 * np.log10(mag + 1e-6)
    if db.shape[1] < columns:
        reps = np.linspace(0, db.shape[1] - 1, columns).round().astype(int)
        db = db[:, reps]
    return db


def auditory_thumbnail(waveform: np.ndarray, sample_rate: int) -> np.ndarray:
    """(96, 128, 3) uint8 spectrogram over the sound's whole length (60 dB range)."""
    db = spectrogram_db(waveform, sample_rate)
    top = float(db.max())
    norm = np.clip((db - (top - 60.0)) / 60.0, 0.0, 1.0)
    return _LUT[(norm * 255).astype(np.uint8)]


def kinetic_thumbnail(trajectory: np.ndarray, times: np.ndarray | None = None) -> np.ndarray:
    """(96, 128, 3) uint8 plot of pan, tilt and eyelids (radians) over time with a legend.

    Args:
        trajectory: (T, 3) radians [pan, tilt, eyelids].
        times: (T,) seconds (default: sample index).
    """

    ss = 2  # draw at twice the size, then downsample: smooth lines
    w, h = WIDTH * ss, HEIGHT * ss
    img = Image.new("RGB", (w, h), (250, 250, 250))
    draw = ImageDraw.Draw(img)
    traj = np.asarray(trajectory, dtype=np.float64)
    t = (
        np.arange(len(traj), dtype=np.float64)
        if times is None
        else np.asarray(times, dtype=np.float64)
    )
    left, right, top, bottom = 4 * ss, w - 4 * ss, 16 * ss, h - 4 * ss
    lo, hi = Y_RANGE

    def y_of(v: np.ndarray) -> np.ndarray:
        return bottom - (np.clip(v, lo, hi) - lo) / (hi - lo) * (bottom - top)

    draw.rectangle([left, top, right, bottom], outline=(200, 200, 200), width=ss)
    zero = float(y_of(np.array([0.0]))[0])
    draw.line([(left, zero), (right, zero)], fill=(210, 210, 210), width=ss)
    if len(traj) >= 2 and t[-1] > t[0]:
        xs = left + (t - t[0]) / (t[-1] - t[0]) * (right - left)
        for j in range(min(3, traj.shape[1] if traj.ndim == 2 else 0)):
            pts = list(zip(xs.tolist(), y_of(traj[:, j]).tolist(), strict=True))
            draw.line(pts, fill=JOINT_COLORS[j], width=2 * ss, joint="curve")
    img = img.resize((WIDTH, HEIGHT), Image.Resampling.LANCZOS)
    draw = ImageDraw.Draw(img)
    x = 4
    for label, color in zip(JOINT_LEGEND, JOINT_COLORS, strict=True):
        draw.rectangle([x, 5, x + 6, 11], fill=color)
        draw.text((x + 9, 2), label, fill=(60, 60, 60))
        x += 15 + int(draw.textlength(label))
    return np.asarray(img)
