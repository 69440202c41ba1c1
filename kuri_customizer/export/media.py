"""Portable asset formats of a bundle: GIF + PNG frames (+ WebM), WAV, joint CSV.

Writers take the library's data objects and return bytes (so a bundle can be assembled in a
temp dir and renamed); readers take bytes and raise ``ValidationError`` naming ``where``.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import io
import os
import tempfile
from collections.abc import Iterator

import numpy as np
from PIL import Image, ImageSequence

from kuri_customizer.errors import ValidationError
from kuri_customizer.export import schema as limits
from kuri_customizer.library.records import AuditoryData, KineticData, VisualData

KINETIC_HEADER = ("time", "pan", "tilt", "eyelids")
"""Columns of a head-movement CSV: seconds, then radians."""


def png_bytes(frame: np.ndarray) -> bytes:
    """One frame, shape (H, W, 3) uint8, as PNG."""

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8), "RGB").save(buf, format="PNG")
    return buf.getvalue()


def gif_bytes(visual: VisualData) -> bytes:
    """The animation as a looping GIF (Pillow; per-frame palette)."""

    frames = [
        Image.fromarray(np.ascontiguousarray(f, dtype=np.uint8), "RGB") for f in visual.frames
    ]
    buf = io.BytesIO()
    duration_ms = max(10, int(round(1000.0 / float(visual.fps))))
    frames[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=frames[1:],
        duration=duration_ms,
        loop=0,
        disposal=1,
    )
    return buf.getvalue()


@functools.lru_cache(maxsize=1)
def webm_codec() -> str | None:
    """The fourcc of a WebM writer the installed OpenCV has (``VP80``/``VP90``), or None."""
    import cv2

    with tempfile.TemporaryDirectory() as tmp:
        for fourcc in ("VP80", "VP90"):
            path = os.path.join(tmp, f"probe_{fourcc}.webm")
            with _quiet_stderr():
                writer = cv2.VideoWriter(path, cv2.VideoWriter.fourcc(*fourcc), 10.0, (16, 16))
            ok = writer.isOpened()
            if ok:
                for _ in range(3):
                    writer.write(np.zeros((16, 16, 3), np.uint8))
            writer.release()
            if ok and os.path.getsize(path) > 0:
                return fourcc
    return None


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence fd 2 briefly: OpenCV's FFmpeg backend prints a harmless tag warning there."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
    finally:
        os.close(saved)


def webm_bytes(visual: VisualData) -> bytes | None:
    """The animation as WebM (VP8/VP9 via OpenCV), or None when no writer is installed."""
    fourcc = webm_codec()
    if fourcc is None:
        return None
    import cv2

    t, h, w, _ = visual.frames.shape
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "animation.webm")
        with _quiet_stderr():
            fcc = cv2.VideoWriter.fourcc(*fourcc)
            writer = cv2.VideoWriter(path, fcc, float(visual.fps), (w, h))
        if not writer.isOpened():
            return None
        for frame in visual.frames:
            writer.write(cv2.cvtColor(np.ascontiguousarray(frame, np.uint8), cv2.COLOR_RGB2BGR))
        writer.release()
        with open(path, "rb") as fh:
            data = fh.read()
    return data or None


def wav_bytes(auditory: AuditoryData) -> bytes:
    """The sound as 16-bit PCM mono WAV."""
    import soundfile as sf

    buf = io.BytesIO()
    wave = np.clip(np.asarray(auditory.waveform, dtype=np.float32), -1.0, 1.0)
    sf.write(buf, wave, int(auditory.sample_rate), format="WAV", subtype="PCM_16")
    return buf.getvalue()


def kinetic_csv(kinetic: KineticData) -> str:
    """The movement as CSV text: ``time,pan,tilt,eyelids`` (seconds, radians)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(KINETIC_HEADER)
    for t, row in zip(kinetic.t, np.asarray(kinetic.trajectory, dtype=np.float64), strict=True):
        writer.writerow([f"{t:.6f}"] + [f"{v:.6f}" for v in row])
    return buf.getvalue()


def read_kinetic_csv(data: bytes, *, where: str) -> KineticData:
    """Parse a head-movement CSV (header ``time,pan,tilt,eyelids``).

    Raises:
        ValidationError: naming ``where`` and the row/column at fault (bad header, not a
            number, not finite, times not strictly increasing, fewer than two rows).
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValidationError(f"{where}: not UTF-8 text ({exc.reason})") from exc
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise ValidationError(f"{where}: not valid CSV ({exc})") from None
    rows = [r for r in rows if any(c.strip() for c in r)]
    if len(rows) - 1 > limits.MAX_MOVEMENT_SAMPLES:
        raise ValidationError(
            f"{where}: {len(rows) - 1} samples; a movement may have at most "
            f"{limits.MAX_MOVEMENT_SAMPLES}"
        )
    if not rows:
        raise ValidationError(f"{where}: empty; expected a header {','.join(KINETIC_HEADER)}")
    header = tuple(c.strip().lower() for c in rows[0])
    if header != KINETIC_HEADER:
        raise ValidationError(
            f"{where}: header {','.join(header)!r}; expected {','.join(KINETIC_HEADER)}"
        )
    values = np.empty((len(rows) - 1, 4), dtype=np.float64)
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != 4:
            raise ValidationError(f"{where}: line {i}: {len(row)} columns; expected 4")
        for j, cell in enumerate(row):
            try:
                values[i - 2, j] = float(cell)
            except ValueError:
                raise ValidationError(
                    f"{where}: line {i}, column {KINETIC_HEADER[j]}: {cell[:40]!r} is not a number"
                ) from None
    if not np.all(np.isfinite(values)):
        bad = int(np.argwhere(~np.isfinite(values))[0][0]) + 2
        raise ValidationError(f"{where}: line {bad}: values must be finite")
    if len(values) < 2:
        raise ValidationError(f"{where}: {len(values)} samples; expected at least 2")
    times = values[:, 0]
    steps = np.diff(times)
    if np.any(steps <= 0):
        bad = int(np.argmax(steps <= 0)) + 3
        raise ValidationError(f"{where}: line {bad}: time must be strictly increasing")
    if times[-1] - times[0] > limits.MAX_MOVEMENT_S:
        raise ValidationError(
            f"{where}: lasts {times[-1] - times[0]:.1f} s; a movement may last at most "
            f"{limits.MAX_MOVEMENT_S:g} s"
        )
    rate = float((len(times) - 1) / (times[-1] - times[0]))
    return KineticData(trajectory=values[:, 1:].copy(), rate=rate, times=times.copy())


def read_wav(data: bytes, *, where: str, expected_samples: int | None = None) -> AuditoryData:
    """Decode a WAV (any channel count; mixed to mono float32).

    Raises:
        ValidationError: when it is not a readable WAV or holds fewer samples than expected
            (a truncated file).
    """
    import soundfile as sf

    try:
        with sf.SoundFile(io.BytesIO(data)) as fh:
            declared = fh.frames
            rate = int(fh.samplerate)
            _check_sound_header(where, declared, rate, int(fh.channels))
            wave = fh.read(dtype="float32", always_2d=True)
    except ValidationError:
        raise
    except Exception as exc:  # untrusted bytes: a decoder may raise anything
        raise ValidationError(f"{where}: not a readable WAV ({_reason(exc)})") from None
    got = len(wave)
    if got == 0:
        raise ValidationError(f"{where}: holds no samples")
    if got < declared:
        raise ValidationError(f"{where}: truncated: {got} of {declared} declared samples")
    if expected_samples is not None and got != expected_samples:
        raise ValidationError(
            f"{where}: {got} samples; signals.json says {expected_samples} (truncated or replaced?)"
        )
    return AuditoryData(waveform=wave.mean(axis=1).astype(np.float32), sample_rate=rate)


def _check_sound_header(where: str, frames: int, rate: int, channels: int) -> None:
    """The limits of docs/deployment.md on what a WAV header declares (before decoding)."""
    if not limits.MIN_SAMPLE_RATE <= rate <= limits.MAX_SAMPLE_RATE:
        raise ValidationError(
            f"{where}: sample rate {rate} Hz; expected {limits.MIN_SAMPLE_RATE}-"
            f"{limits.MAX_SAMPLE_RATE} Hz"
        )
    if not 1 <= channels <= limits.MAX_CHANNELS:
        raise ValidationError(f"{where}: {channels} channels; expected 1-{limits.MAX_CHANNELS}")
    if frames > limits.MAX_SOUND_S * rate:
        raise ValidationError(
            f"{where}: lasts {frames / rate:.1f} s; a sound may last at most "
            f"{limits.MAX_SOUND_S:g} s"
        )


def _check_image_size(where: str, img: object) -> None:
    w, h = getattr(img, "size", (0, 0))
    if w > limits.MAX_SIDE or h > limits.MAX_SIDE:
        raise ValidationError(
            f"{where}: {w}x{h} pixels; a frame may be at most {limits.MAX_SIDE}x{limits.MAX_SIDE}"
        )


def read_png(data: bytes, *, where: str) -> np.ndarray:
    """Decode one PNG frame to (H, W, 3) uint8.

    Raises:
        ValidationError: when it is not a readable image.
    """

    try:
        with Image.open(io.BytesIO(data)) as img:  # reads the header only
            _check_image_size(where, img)
            return np.asarray(img.convert("RGB"), dtype=np.uint8)
    except ValidationError:
        raise
    except Exception as exc:  # untrusted bytes: a decoder may raise anything
        raise ValidationError(f"{where}: not a readable image ({_reason(exc)})") from None


def read_gif(data: bytes, *, where: str, keep: bool = True) -> np.ndarray:
    """Decode a GIF to frames, shape (T, H, W, 3) uint8 (with ``keep=False`` only check it and
    return the first frame, shape (1, H, W, 3): one frame in memory at a time).

    Raises:
        ValidationError: when it is not a readable GIF, its frames differ in size, or it is
            over the limits (``MAX_FRAMES`` frames, ``MAX_SIDE`` pixels a side; both checked
            before the frame is decoded).
    """

    frames: list[np.ndarray] = []
    count = 0
    shape: tuple[int, ...] | None = None
    try:
        with Image.open(io.BytesIO(data)) as img:
            if img.format != "GIF":
                raise ValidationError(f"{where}: is {img.format}, expected GIF")
            _check_image_size(where, img)
            for f in ImageSequence.Iterator(img):
                count += 1
                if count > limits.MAX_FRAMES:
                    raise ValidationError(
                        f"{where}: more than {limits.MAX_FRAMES} frames; the limit is "
                        f"{limits.MAX_FRAMES}"
                    )
                _check_image_size(where, f)
                frame = np.asarray(f.convert("RGB"), dtype=np.uint8)
                if shape is None:
                    shape = frame.shape
                elif frame.shape != shape:
                    raise ValidationError(f"{where}: GIF frames differ in size")
                if keep or not frames:
                    frames.append(frame)
    except ValidationError:
        raise
    except Exception as exc:  # untrusted bytes: a decoder may raise anything
        raise ValidationError(f"{where}: not a readable GIF ({_reason(exc)})") from None
    if not frames:
        raise ValidationError(f"{where}: GIF holds no frames")
    return np.stack(frames)


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())[:120]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
