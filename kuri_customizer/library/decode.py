"""Decoding a user's media files into the library's arrays, in a child process.

Native decoders (FFmpeg inside OpenCV, libsndfile) may crash or hang on a malformed file; the
:class:`Decoder` runs them in a separate process with a per-file timeout, so such a file
costs only itself: the worker is restarted and the file is reported with the reason.

Every decode writes a ``.npz`` into the data directory's cache (atomically), so the original
file may later move or disappear.
"""

from __future__ import annotations

import contextlib
import csv
import io
import multiprocessing as mp
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageSequence

from kuri_customizer.library.records import JOINT_LABELS, JOINT_MAX, JOINT_MIN
from kuri_customizer.names import Modality
from kuri_customizer.paths import atomic_write_bytes

VIDEO_EXT = (".gif", ".mp4", ".webm", ".avi", ".mov", ".mkv", ".m4v")
STILL_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".webp")
AUDIO_EXT = (".wav", ".mp3", ".ogg", ".flac")
TRAJ_EXT = (".csv", ".npy")
EXTENSIONS: dict[Modality, tuple[str, ...]] = {
    Modality.VISUAL: VIDEO_EXT + STILL_EXT,
    Modality.AUDITORY: AUDIO_EXT,
    Modality.KINETIC: TRAJ_EXT,
}
MAX_SIDE = 256
"""Imported frames are downscaled so that their longer side is at most this many pixels."""
MAX_FRAMES = 300
"""At most this many frames of a video are kept."""
MAX_AUDIO_S = 60.0
DEFAULT_KINETIC_RATE = 10.0
"""Samples per second of a trajectory without a time column."""


class DecodeError(Exception):
    """A file that cannot be imported; the message says why (one line)."""


@dataclass(frozen=True)
class Decoded:
    """What the worker wrote: the cache file and a summary for the record."""

    cache_file: str
    """Absolute path of the written ``.npz``."""
    duration_s: float
    """Length in seconds."""
    summary: str
    """Short data summary for the description ("24 frames 64x48 at 12 fps")."""


# ---- decoders (run in the worker) ----------------------------------------------------------
def decode_visual(path: Path) -> dict[str, Any]:
    """Frames (T, H, W, 3) uint8 RGB and fps of a GIF/video/still."""
    import cv2

    ext = path.suffix.lower()
    if ext in STILL_EXT:
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise DecodeError("not a readable image")
        return {"frames": _fit(img[None, ..., ::-1]), "fps": np.float64(1.0)}
    if ext == ".gif":
        return _decode_gif(path)
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise DecodeError("not a readable video")
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        frames: list[np.ndarray] = []
        while len(frames) < MAX_FRAMES:
            ok, frame = cap.read()
            if not ok:
                break
            frames.append(_fit(frame[None, ..., ::-1])[0])
    finally:
        cap.release()
    if not frames:
        raise DecodeError("the video holds no decodable frame")
    if not np.isfinite(fps) or not 1.0 <= fps <= 120.0:
        fps = 15.0
    return {"frames": np.stack(frames), "fps": np.float64(fps)}


def _decode_gif(path: Path) -> dict[str, Any]:

    try:
        with Image.open(path) as im:
            frames, durations = [], []
            for frame in ImageSequence.Iterator(im):
                frames.append(_fit(np.asarray(frame.convert("RGB"))[None])[0])
                durations.append(float(frame.info.get("duration", 100) or 100))
                if len(frames) >= MAX_FRAMES:
                    break
    except (OSError, ValueError, SyntaxError) as exc:
        raise DecodeError(f"not a readable GIF ({exc})") from exc
    if not frames:
        raise DecodeError("the GIF holds no frame")
    fps = 1000.0 / max(10.0, float(np.median(durations)))
    return {"frames": np.stack(frames), "fps": np.float64(fps)}


def _fit(frames: np.ndarray) -> np.ndarray:
    """Downscale (T, H, W, 3) so the longer side is ≤ MAX_SIDE; contiguous uint8."""
    import cv2

    t, h, w = frames.shape[:3]
    if h == 0 or w == 0:
        raise DecodeError("the image is empty")
    scale = MAX_SIDE / max(h, w)
    if scale < 1.0:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        frames = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_AREA) for f in frames])
    return np.ascontiguousarray(frames[..., :3], dtype=np.uint8)


def decode_auditory(path: Path) -> dict[str, Any]:
    """Mono float32 waveform in [-1, 1] and sample rate of a WAV/MP3/OGG/FLAC file."""
    import soundfile as sf

    try:
        with sf.SoundFile(str(path)) as f:
            sr = int(f.samplerate)
            frames = min(
                int(f.frames) if f.frames > 0 else int(MAX_AUDIO_S * sr), int(MAX_AUDIO_S * sr)
            )
            data = f.read(frames=frames, dtype="float32", always_2d=True)
    except (RuntimeError, sf.LibsndfileError, TypeError, ValueError) as exc:
        raise DecodeError(f"not a readable sound ({' '.join(str(exc).split())})") from exc
    if data.size == 0:
        raise DecodeError("the sound holds no samples")
    wave = data.mean(axis=1).astype(np.float32)
    if not np.all(np.isfinite(wave)):
        raise DecodeError("the sound holds non-finite samples")
    peak = float(np.max(np.abs(wave)))
    if peak > 1.0:
        wave /= peak
    return {"waveform": wave, "sample_rate": np.int64(sr)}


def decode_kinetic(path: Path) -> dict[str, Any]:
    """Trajectory (T, 3) radians [pan, tilt, eyelids] (+ optional times) of a CSV/NPY file."""
    times = None
    if path.suffix.lower() == ".npy":
        try:
            traj = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise DecodeError(f"not a readable .npy array ({exc})") from exc
        if traj.ndim != 2 or traj.shape[1] != 3:
            raise DecodeError(
                f"expected an array of shape (T, 3) [pan, tilt, eyelids], got {traj.shape}"
            )
        traj = traj.astype(np.float64)
    else:
        traj, times = _read_traj_csv(path)
    return validate_trajectory(traj, times)


def _read_traj_csv(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise DecodeError(f"not a readable CSV ({exc})") from exc
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if not rows:
        raise DecodeError("the CSV is empty")
    header = [c.strip().lower() for c in rows[0]]
    if not _is_number(header[0]):
        missing = [j for j in JOINT_LABELS if j not in header]
        if missing:
            raise DecodeError(
                f"header {rows[0]} lacks column(s) {missing}; expected pan,tilt,eyelids[,time]"
            )
        cols = [header.index(j) for j in JOINT_LABELS]
        tcol = header.index("time") if "time" in header else None
        body = rows[1:]
    else:
        ncol = len(rows[0])
        if ncol not in (3, 4):
            raise DecodeError(
                f"expected 3 columns pan,tilt,eyelids (or time + those 3), got {ncol}"
            )
        cols, tcol = ([0, 1, 2], None) if ncol == 3 else ([1, 2, 3], 0)
        body = rows
    need = max(cols + ([tcol] if tcol is not None else []))
    values, times = [], []
    for n, row in enumerate(body, start=2 if body is not rows else 1):
        if len(row) <= need:
            raise DecodeError(f"line {n}: expected {need + 1} columns, got {len(row)}")
        try:
            values.append([float(row[c]) for c in cols])
            if tcol is not None:
                times.append(float(row[tcol]))
        except ValueError as exc:
            raise DecodeError(f"line {n}: not a number ({exc})") from exc
    return np.array(values, dtype=np.float64).reshape(-1, 3), (
        np.array(times) if tcol is not None else None
    )


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def validate_trajectory(traj: np.ndarray, times: np.ndarray | None) -> dict[str, Any]:
    """Check shape, finiteness, time order and Kuri's working ranges; returns npz fields.

    Raises:
        DecodeError: naming the first offending sample, joint, value and range.
    """
    if len(traj) < 2:
        raise DecodeError(f"a trajectory needs at least 2 samples, got {len(traj)}")
    if not np.all(np.isfinite(traj)):
        row = int(np.argwhere(~np.isfinite(traj))[0][0])
        raise DecodeError(f"sample {row}: non-finite joint value")
    tol = 1e-6
    bad = (traj < JOINT_MIN - tol) | (traj > JOINT_MAX + tol)
    if bad.any():
        row, col = (int(x) for x in np.argwhere(bad)[0])
        raise DecodeError(
            f"sample {row}: {JOINT_LABELS[col]} = {traj[row, col]:.4g} rad is outside Kuri's working "
            f"range [{JOINT_MIN[col]}, {JOINT_MAX[col]}]"
        )
    traj = np.clip(traj, JOINT_MIN, JOINT_MAX)
    if times is not None:
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise DecodeError("the time column must be finite and strictly increasing")
        times = times - times[0]
        rate = (len(times) - 1) / float(times[-1])
    else:
        rate = DEFAULT_KINETIC_RATE
    return {
        "trajectory": traj,
        "rate": np.float64(rate),
        "times": np.asarray(times if times is not None else [], dtype=np.float64),
    }


def decode_to(path: Path, modality: Modality, dest: Path) -> Decoded:
    """Decode ``path`` and write its arrays to ``dest`` (``.npz``, atomic)."""

    fn = {
        Modality.VISUAL: decode_visual,
        Modality.AUDITORY: decode_auditory,
        Modality.KINETIC: decode_kinetic,
    }
    arrays = fn[modality](path)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(dest, buf.getvalue())
    if modality is Modality.VISUAL:
        f = arrays["frames"]
        dur = 0.0 if len(f) == 1 else len(f) / float(arrays["fps"])
        summary = (
            "still image" if len(f) == 1 else f"{len(f)} frames at {float(arrays['fps']):.3g} fps"
        )
        summary += f", {f.shape[2]}x{f.shape[1]} px"
    elif modality is Modality.AUDITORY:
        dur = len(arrays["waveform"]) / float(arrays["sample_rate"])
        summary = f"{dur:.2f} s at {int(arrays['sample_rate'])} Hz"
    else:
        tr = arrays["trajectory"]
        dur = (len(tr) - 1) / float(arrays["rate"])
        summary = f"{len(tr)} samples over {dur:.2f} s"
    return Decoded(cache_file=str(dest), duration_s=float(dur), summary=summary)


# ---- the child process -------------------------------------------------------------------
def _serve(conn: Any) -> None:
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        if job == "ping":
            conn.send(("ok", "pong"))
            continue
        path, modality, dest = job
        try:
            conn.send(("ok", decode_to(Path(path), Modality(modality), Path(dest))))
        except DecodeError as exc:
            conn.send(("error", str(exc)))
        except Exception as exc:  # noqa: BLE001 - any failure of a decoder is that file's fault
            conn.send(("error", f"{type(exc).__name__}: {' '.join(str(exc).split())}"))


class Decoder:
    """A decoding worker process; a file that crashes or hangs it is reported and skipped."""

    def __init__(self, *, timeout_s: float = 30.0, in_process: bool = False) -> None:
        """Args:
        timeout_s: seconds one file may take.
        in_process: decode in this process (trusted files, tests).
        """
        self.timeout_s = float(timeout_s)
        self.in_process = in_process
        self._proc: Any = None
        self._conn: Any = None

    def _start(self) -> None:
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child,), daemon=True)
        self._proc.start()
        child.close()
        self._conn = parent
        self._conn.send("ping")
        if not self._conn.poll(120.0):
            self._kill()
            raise DecodeError("the decoding worker did not start")
        self._conn.recv()

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.join(5)
        self._proc = self._conn = None

    def decode(self, path: Path, modality: Modality, dest: Path) -> Decoded:
        """Decode one file into ``dest``.

        Raises:
            DecodeError: the file is broken, crashed the decoder or took too long.
        """
        if self.in_process:
            try:
                return decode_to(path, modality, dest)
            except DecodeError:
                raise
            except Exception as exc:  # noqa: BLE001
                raise DecodeError(f"{type(exc).__name__}: {' '.join(str(exc).split())}") from exc
        if self._proc is None or not self._proc.is_alive():
            self._start()
        try:
            self._conn.send((str(path), modality.value, str(dest)))
            if not self._conn.poll(self.timeout_s):
                self._kill()
                raise DecodeError(f"decoding took longer than {self.timeout_s:g} s (stopped)")
            status, value = self._conn.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
            code = self._proc.exitcode if self._proc is not None else None
            self._kill()
            raise DecodeError(f"the decoder crashed on this file (exit code {code})") from None
        if status != "ok":
            raise DecodeError(value)
        return value

    def close(self) -> None:
        """Stop the worker."""
        if self._conn is not None:
            with contextlib.suppress(BrokenPipeError, OSError):
                self._conn.send(None)
        if self._proc is not None:
            self._proc.join(2)
            if self._proc.is_alive():
                self._proc.kill()
        self._proc = self._conn = None

    def __enter__(self) -> Decoder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
