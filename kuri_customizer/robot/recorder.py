"""An output that records a playback for timing checks and saves it as ``.npz``.

    rec = RecorderOutput("run.npz")            # saved when the playback ends
    player = SignalPlayer(outputs=[rec]); player.play(kinetic=data); player.wait()
    rec.timing()  # {"joint_rate_hz": 30.0, "frame_rate_hz": ..., "start_skew_s": ...}

Arrays in the file: ``joint_t`` (K,), ``commanded`` (K, 3), ``executed`` (K, 3) radians;
``frame_t`` (F,), ``frame_index`` (F,); ``sound_request_t`` (S,); ``sound_start_t`` (S,) (the
sink's own report, NaN where no sink played it); ``info`` and ``stop_reason`` (JSON/text).
"""

from __future__ import annotations

import io
import json
import threading
from pathlib import Path

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.records import AuditoryData
from kuri_customizer.paths import atomic_write_bytes

REQUIRED_KEYS = (
    "joint_t",
    "commanded",
    "executed",
    "frame_t",
    "frame_index",
    "sound_request_t",
    "sound_start_t",
)


class RecorderOutput:
    """Collects every event of the current playback (a new playback clears it)."""

    def __init__(self, path: Path | str | None = None) -> None:
        """Args:
        path: Where to save the ``.npz`` when a playback ends (None: keep in memory only).
        """
        self.path = Path(path) if path is not None else None
        self._lock = threading.Lock()
        self._clear()

    def _clear(self) -> None:
        self.info: dict = {}
        self.joint_t: list[float] = []
        self.commanded: list[np.ndarray] = []
        self.executed: list[np.ndarray] = []
        self.frame_t: list[float] = []
        self.frame_index: list[int] = []
        self.sound_request_t: list[float] = []
        self.sound_start_t: list[float] = []
        self.stop_reason = ""
        self.stop_t = float("nan")

    # -- PlayerOutput ----------------------------------------------------------------------
    def on_start(self, info: dict) -> None:
        """Start a new recording."""
        with self._lock:
            self._clear()
            self.info = {k: v for k, v in info.items() if _jsonable(v)}

    def on_joints(self, t: float, commanded: np.ndarray, executed: np.ndarray) -> None:
        """Record one control tick."""
        with self._lock:
            self.joint_t.append(float(t))
            self.commanded.append(np.array(commanded, dtype=np.float64))
            self.executed.append(np.array(executed, dtype=np.float64))

    def on_frame(self, t: float, index: int, frame: np.ndarray) -> None:
        """Record when a screen frame was shown."""
        with self._lock:
            self.frame_t.append(float(t))
            self.frame_index.append(int(index))

    def on_sound(self, t: float, sound: AuditoryData) -> float | None:
        """Record the request; the recorder plays nothing."""
        with self._lock:
            self.sound_request_t.append(float(t))
            self.sound_start_t.append(float("nan"))
        return None

    def on_sound_started(self, t: float, sink: str) -> None:
        """A sink's report of when the sound really started (first report per request wins)."""
        with self._lock:
            if self.sound_start_t and np.isnan(self.sound_start_t[-1]):
                self.sound_start_t[-1] = float(t)

    def on_stop(self, t: float, reason: str) -> None:
        """Finish the recording and save it if a path was given."""
        with self._lock:
            self.stop_reason = reason
            self.stop_t = float(t)
        if self.path is not None:
            self.save(self.path)

    # -- results ---------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        """The recording as arrays (see the module docstring)."""
        with self._lock:
            return {
                "joint_t": np.array(self.joint_t, dtype=np.float64),
                "commanded": np.array(self.commanded, dtype=np.float64).reshape(-1, 3),
                "executed": np.array(self.executed, dtype=np.float64).reshape(-1, 3),
                "frame_t": np.array(self.frame_t, dtype=np.float64),
                "frame_index": np.array(self.frame_index, dtype=np.int64),
                "sound_request_t": np.array(self.sound_request_t, dtype=np.float64),
                "sound_start_t": np.array(self.sound_start_t, dtype=np.float64),
                "stop_t": np.array(self.stop_t),
                "info": np.array(json.dumps(self.info, sort_keys=True)),
                "stop_reason": np.array(self.stop_reason),
            }

    def save(self, path: Path | str) -> Path:
        """Write the recording to ``path`` (``.npz``, atomically)."""
        buf = io.BytesIO()
        np.savez_compressed(buf, **self.arrays())  # type: ignore[arg-type]
        atomic_write_bytes(Path(path), buf.getvalue())
        return Path(path)

    def timing(self) -> dict[str, float]:
        """Timing of the recording; see :func:`timing_of`."""
        return timing_of(self.arrays())


def load_recording(path: Path | str) -> dict[str, np.ndarray]:
    """Read a recording saved by :meth:`RecorderOutput.save`.

    Raises:
        ValidationError: naming the file when it is not a recording.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            out = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ValidationError(f"{path}: not a readable .npz recording ({exc})") from exc
    missing = [k for k in REQUIRED_KEYS if k not in out]
    if missing:
        raise ValidationError(f"{path}: not a playback recording (missing {', '.join(missing)})")
    return out


def timing_of(rec: dict[str, np.ndarray]) -> dict[str, float]:
    """Rates and start skew of a recording.

    Returns:
        ``joint_rate_hz`` and ``frame_rate_hz`` (ticks/frames per second over the run, NaN with
        fewer than two), ``joint_jitter_s`` (95th percentile of |interval − median|),
        ``start_skew_s`` (largest gap between the first joint tick, the first frame and the
        sound's reported start, over the modalities present; NaN with only one).
    """

    def rate(t: np.ndarray) -> float:
        return float((len(t) - 1) / (t[-1] - t[0])) if len(t) > 1 and t[-1] > t[0] else float("nan")

    jt, ft = rec["joint_t"], rec["frame_t"]
    starts = []
    if len(jt):
        starts.append(float(jt[0]))
    if len(ft):
        starts.append(float(ft[0]))
    ss = rec["sound_start_t"]
    if len(ss):
        starts.append(float(ss[0]) if np.isfinite(ss[0]) else float(rec["sound_request_t"][0]))
    jitter = float("nan")
    if len(jt) > 2:
        d = np.diff(jt)
        jitter = float(np.percentile(np.abs(d - np.median(d)), 95))
    return {
        "joint_rate_hz": rate(jt),
        "frame_rate_hz": rate(ft),
        "joint_jitter_s": jitter,
        "start_skew_s": (max(starts) - min(starts)) if len(starts) > 1 else float("nan"),
    }


def _jsonable(v: object) -> bool:
    try:
        json.dumps(v)
    except (TypeError, ValueError):
        return False
    return True
