"""Sound out of the local speaker through simpleaudio (optional; off by default).

Where simpleaudio is missing or no sound device can be opened, the first attempt warns once
(``RuntimeWarning``, also logged) and every later sound is skipped silently: playback never
crashes and never hangs (opening the device runs in a helper thread with a time limit).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import threading
import time
import warnings
from typing import Any

import numpy as np

from kuri_customizer.library.records import AuditoryData

log = logging.getLogger(__name__)
OPEN_TIMEOUT_S = 1.0
"""Longest wait for the audio device to accept a buffer."""

_warned = False
_warn_lock = threading.Lock()


def _warn_once(message: str) -> None:
    global _warned
    with _warn_lock:
        if _warned:
            return
        _warned = True
    log.info(message)
    warnings.warn(message, RuntimeWarning, stacklevel=3)


_alsa_quiet: Any = None


def _silence_alsa_errors() -> None:
    """Route libasound's own error prints (``ALSA lib pcm.c: ... Unknown PCM``) to nowhere;
    our one warning says what happened. Harmless where libasound is absent."""
    global _alsa_quiet
    if _alsa_quiet is not None:
        return

    name = ctypes.util.find_library("asound")
    if not name:
        _alsa_quiet = False
        return
    try:
        lib = ctypes.CDLL(name)
        handler_t = ctypes.CFUNCTYPE(
            None, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p
        )
        _alsa_quiet = handler_t(lambda *args: None)  # kept alive: libasound holds the pointer
        lib.snd_lib_error_set_handler(_alsa_quiet)
    except (OSError, AttributeError):
        _alsa_quiet = False


class SpeakerOutput:
    """A :class:`~kuri_customizer.robot.outputs.PlayerOutput` that plays the sound locally."""

    def __init__(self, *, open_timeout_s: float = OPEN_TIMEOUT_S) -> None:
        """Args:
        open_timeout_s: Give up on a device that does not start within this many seconds.
        """
        self.open_timeout_s = float(open_timeout_s)
        self.available: bool | None = None
        """None until the first sound; then whether the device works."""
        self._play: Any = None
        self._origin: float | None = None
        self._lock = threading.Lock()

    def on_start(self, info: dict) -> None:
        """Remember the player's clock origin (``info["clock_origin"]``, perf_counter s)."""
        origin = info.get("clock_origin")
        self._origin = float(origin) if isinstance(origin, (int, float)) else None

    def on_joints(self, t: float, commanded: np.ndarray, executed: np.ndarray) -> None:
        """Ignored."""

    def on_frame(self, t: float, index: int, frame: np.ndarray) -> None:
        """Ignored."""

    def on_sound(self, t: float, sound: AuditoryData) -> float | None:
        """Start the sound; return when the device accepted it (player clock), or None."""
        if self.available is False:
            return None
        called = time.perf_counter()
        try:
            import simpleaudio
        except ImportError:
            self.available = False
            _warn_once("no local sound: simpleaudio is not installed (pip install simpleaudio)")
            return None
        _silence_alsa_errors()
        pcm = (np.clip(np.asarray(sound.waveform, np.float32), -1, 1) * 32767).astype("<i2")
        result: dict[str, Any] = {}

        def start() -> None:
            try:
                result["play"] = simpleaudio.play_buffer(
                    pcm.tobytes(), 1, 2, int(sound.sample_rate)
                )
                result["at"] = time.perf_counter()
            except Exception as exc:  # simpleaudio's own error type: any failure = no device
                result["error"] = exc

        if self.available:
            start()  # the device opened before: start in this thread, no hand-over delay
        else:
            # First use: open the device in a helper thread so a stuck driver cannot hang us.
            worker = threading.Thread(target=start, name="kuri-speaker-open", daemon=True)
            worker.start()
            worker.join(self.open_timeout_s)
            if worker.is_alive():
                result["error"] = "timed out"
        if "error" in result:
            self.available = False
            _warn_once(f"no local sound device ({result['error']}); continuing without sound")
            return None
        self.available = True
        with self._lock:
            self._stop_current()
            self._play = result["play"]
        at = float(result["at"])
        if self._origin is not None:
            return at - self._origin
        return t + (at - called)

    def on_stop(self, t: float, reason: str) -> None:
        """Stop a sound still playing."""
        with self._lock:
            self._stop_current()

    def _stop_current(self) -> None:
        if self._play is not None:
            with contextlib.suppress(Exception):  # already finished or device gone
                self._play.stop()
            self._play = None
