"""Play one visual, one auditory and one kinetic behavior together, on one clock.

    player = SignalPlayer(backend="mujoco", outputs=[RecorderOutput("run.npz")])
    player.play(visual=v, auditory=a, kinetic=k, loop=False)   # returns at once
    player.wait()

The clock is ``time.perf_counter()`` (0 at the start of a playback); with ``realtime=False``
it is virtual and the playback runs as fast as the CPU allows. At t = 0 the sound is started,
the first screen frame shown and the first joint tick sent, in that order, by the same thread.

- Joints: ticks at ``control_hz`` (30 Hz); at tick k the outputs get the commanded and the
  executed joints, then the backend is told the next commanded target and stepped to the next
  tick (see :mod:`kuri_customizer.robot.backends.base`). Without a kinetic behavior the head
  goes to (and holds) the neutral pose.
- Screen: frame ``⌊t · fps⌋ mod T`` at ``max(fps, MIN_FRAME_HZ)`` updates per second; a short
  animation repeats while the signal lasts.
- Sound: started once per cycle; each output's ``on_sound`` may report when its sink really
  started, which is passed on to outputs that have ``on_sound_started``.
- A cycle lasts as long as the longest modality; ``loop=True`` repeats cycles until ``stop()``
  (or ``cycles``, or ``at_least_s``); ``fill=True`` repeats a shorter sound or movement within
  the cycle, so every part lasts as long as the longest.

``play()`` may be called from any thread (viser GUI callbacks included); a new play stops the
previous one first.
"""

from __future__ import annotations

import logging
import threading
import time
import warnings
from collections.abc import Iterable
from typing import Any, Protocol

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.records import JOINT_NEUTRAL, AuditoryData, KineticData, VisualData
from kuri_customizer.robot.backends import make_backend
from kuri_customizer.robot.backends.base import SimBackend
from kuri_customizer.robot.outputs import PlayerOutput
from kuri_customizer.robot.trajectory import CONTROL_HZ, control_times, resample

log = logging.getLogger(__name__)
MIN_FRAME_HZ = 15.0
"""Screen updates per second at least (slower animations repeat frames)."""
_SOUND, _FRAME, _JOINT = 0, 1, 2


class Player(Protocol):
    """What the app and the CLI drive: :class:`SignalPlayer`, or a test's synchronous one."""

    def play(
        self,
        visual: VisualData | None = None,
        auditory: AuditoryData | None = None,
        kinetic: KineticData | None = None,
        *,
        loop: bool = False,
        info: dict | None = None,
        cycles: int | None = None,
        fill: bool = False,
        at_least_s: float | None = None,
    ) -> None:
        """Start playing (non-blocking); stops a playback in progress first."""
        ...

    def stop(self) -> None:
        """Stop the playback in progress (if any)."""
        ...

    def close(self) -> None:
        """Stop and free what the player holds (backend, threads)."""
        ...


class SignalPlayer:
    """Plays signals on a simulated Kuri and hands every event to its outputs."""

    def __init__(
        self,
        backend: str | SimBackend = "mujoco",
        outputs: Iterable[PlayerOutput] = (),
        *,
        control_hz: float = CONTROL_HZ,
        realtime: bool = True,
    ) -> None:
        """Args:
        backend: A backend name for :func:`make_backend` or a backend instance (owned after).
        outputs: Receivers of the playback's events.
        control_hz: Joint target rate (Hz).
        realtime: Follow the wall clock; False runs as fast as possible (for checks).
        """
        if not (control_hz > 0):
            raise ValidationError(f"control_hz: expected a positive rate, got {control_hz!r}")
        self.backend: SimBackend = make_backend(backend) if isinstance(backend, str) else backend
        self.control_hz = float(control_hz)
        self.realtime = bool(realtime)
        self._outputs: tuple[PlayerOutput, ...] = tuple(outputs)
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._done = threading.Event()
        self._done.set()
        self._broken: set[int] = set()
        self.last_reason = ""
        """How the last playback ended (``finished``, ``stopped``, ``error: ...``)."""

    # -- outputs -------------------------------------------------------------------------
    def add_output(self, output: PlayerOutput) -> None:
        """Also send events to ``output`` (takes effect at the next event)."""
        with self._lock:
            if output not in self._outputs:
                self._outputs = (*self._outputs, output)

    def remove_output(self, output: PlayerOutput) -> None:
        """Stop sending events to ``output``."""
        with self._lock:
            self._outputs = tuple(o for o in self._outputs if o is not output)

    @property
    def outputs(self) -> tuple[PlayerOutput, ...]:
        """The current outputs."""
        return self._outputs

    # -- control -------------------------------------------------------------------------
    def play(
        self,
        visual: VisualData | None = None,
        auditory: AuditoryData | None = None,
        kinetic: KineticData | None = None,
        *,
        loop: bool = False,
        info: dict | None = None,
        cycles: int | None = None,
        fill: bool = False,
        at_least_s: float | None = None,
    ) -> None:
        """Start playing (non-blocking); stops a playback in progress first.

        Args:
            visual: Screen animation.
            auditory: Sound.
            kinetic: Head/eyelid movement.
            loop: Repeat the signal until :meth:`stop` (or ``cycles``).
            info: Extra fields for the outputs' ``on_start``.
            cycles: With ``loop``, stop after this many cycles (None: endless).
            fill: Repeat a shorter sound or movement until the cycle (the longest part)
                ends, as the screen animation always does.
            at_least_s: With ``loop`` and no ``cycles``: stop after the first cycle that ends
                past this many seconds, and after 2 cycles at the earliest.

        Raises:
            ValidationError: when nothing is given or a behavior's data is malformed.
        """
        plan = _Plan.make(visual, auditory, kinetic, control_hz=self.control_hz, fill=fill)
        if cycles is not None and cycles < 1:
            raise ValidationError(f"cycles: expected at least 1, got {cycles}")
        if loop and cycles is None and at_least_s is not None:
            cycles = max(2, int(np.ceil(at_least_s / plan.duration - 1e-9)))
        n_cycles = (cycles if loop else 1) or 0
        meta = dict(info or {})
        meta.update(plan.info(loop=loop))
        with self._lock:
            # Stop the previous playback without waiting here (the caller may be a GUI
            # callback); the new thread waits for it before it touches the backend.
            previous = self._thread
            self._stop.set()
            self._stop = threading.Event()
            self._done = threading.Event()
            thread = threading.Thread(
                target=self._run,
                args=(plan, n_cycles, meta, self._stop, self._done, previous),
                name="kuri-signal-player",
                daemon=True,
            )
            self._thread = thread
            thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the playback in progress (if any) and wait for it to end."""
        with self._lock:
            thread, stop = self._thread, self._stop
        stop.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the playback ends; True if it has ended (False on timeout)."""
        return self._done.wait(timeout)

    @property
    def is_playing(self) -> bool:
        """A playback is in progress."""
        return not self._done.is_set()

    def close(self) -> None:
        """Stop and free the backend."""
        self.stop()
        close = getattr(self.backend, "close", None)
        if close is not None:
            close()

    # -- the playback thread -----------------------------------------------------------------
    def _emit(self, method: str, *args: Any) -> list[tuple[PlayerOutput, Any]]:
        results = []
        for out in self._outputs:
            fn = getattr(out, method, None)
            if fn is None:
                continue
            try:
                results.append((out, fn(*args)))
            except Exception as exc:  # a broken output must not stop the others
                if id(out) not in self._broken:
                    self._broken.add(id(out))
                    msg = f"player output {type(out).__name__}.{method} failed: {exc!r}"
                    log.info(msg)
                    warnings.warn(msg, RuntimeWarning, stacklevel=2)
        return results

    def _run(
        self,
        plan: _Plan,
        n_cycles: int,
        info: dict,
        stop: threading.Event,
        done: threading.Event,
        previous: threading.Thread | None,
    ) -> None:
        """The playback; ``n_cycles`` 0 loops until stopped."""
        if previous is not None and previous is not threading.current_thread():
            previous.join()
        origin = time.perf_counter()
        info["clock_origin"] = origin
        reason = "finished"
        now = 0.0
        try:
            self._emit("on_start", info)
            cycle = 0
            commanded = plan.commanded()
            while True:
                base = cycle * plan.duration
                last = n_cycles > 0 and cycle == n_cycles - 1
                ticks = plan.joint_t if last else plan.joint_t[plan.joint_t < plan.duration - 1e-9]
                events = [(float(t), _SOUND, 0) for t in plan.sound_t]
                events += [(float(t), _FRAME, i) for i, t in enumerate(plan.frame_t)]
                events += [(float(t), _JOINT, k) for k, t in enumerate(ticks)]
                events.sort()
                for t_rel, kind, idx in events:
                    t_ev = base + t_rel
                    if self.realtime:
                        delay = origin + t_ev - time.perf_counter()
                        if delay > 0 and stop.wait(delay):
                            raise _Stopped
                        now = time.perf_counter() - origin
                    else:
                        if stop.is_set():
                            raise _Stopped
                        now = t_ev
                    if kind == _SOUND:
                        self._sound(now, plan.auditory)  # type: ignore[arg-type]
                    elif kind == _FRAME:
                        assert plan.visual is not None
                        fi = int(np.floor(t_rel * plan.visual.fps + 1e-9)) % len(plan.visual.frames)
                        self._emit("on_frame", now, fi, plan.visual.frames[fi])
                    else:
                        executed = self.backend.joint_positions()
                        self._emit("on_joints", now, commanded[idx].copy(), executed)
                        if idx + 1 < len(ticks):
                            target, dt = commanded[idx + 1], ticks[idx + 1] - ticks[idx]
                        elif not last:
                            target, dt = commanded[0], plan.duration - ticks[idx]
                        else:
                            continue
                        self.backend.set_targets(target)
                        self.backend.step(float(dt))
                if last:
                    break
                cycle += 1
            now = (time.perf_counter() - origin) if self.realtime else (cycle + 1) * plan.duration
        except _Stopped:
            reason = "stopped"
            now = (time.perf_counter() - origin) if self.realtime else now
        except Exception as exc:  # report, never leave the thread silently
            reason = f"error: {exc}"
            log.exception("signal playback failed")
        finally:
            self.last_reason = reason
            self._emit("on_stop", now, reason)
            done.set()

    def _sound(self, now: float, sound: AuditoryData) -> None:
        reports = self._emit("on_sound", now, sound)
        for out, started in reports:
            if started is None:
                continue
            for listener in self._outputs:
                fn = getattr(listener, "on_sound_started", None)
                if fn is not None:
                    try:
                        fn(float(started), type(out).__name__)
                    except Exception as exc:
                        log.warning("on_sound_started failed: %r", exc)


class _Stopped(Exception):
    pass


class _Plan:
    """The schedule of one cycle, computed before the playback starts."""

    def __init__(
        self,
        visual: VisualData | None,
        auditory: AuditoryData | None,
        kinetic: KineticData | None,
        *,
        control_hz: float,
        fill: bool = False,
    ) -> None:
        self.visual, self.auditory, self.kinetic = visual, auditory, kinetic
        self.control_hz = control_hz
        self.fill = fill
        durations = [0.0]
        if kinetic is not None:
            self.kin_t, self.kin_q = resample(kinetic, control_hz)
            durations.append(float(self.kin_t[-1]))
        if visual is not None:
            durations.append(visual.duration_s)
        if auditory is not None:
            durations.append(auditory.duration_s)
        self.duration = max(max(durations), 1.0 / control_hz)
        self.joint_t = control_times(self.duration, control_hz)
        self.frame_hz = 0.0
        self.frame_t = np.zeros(0)
        if visual is not None:
            self.frame_hz = max(float(visual.fps), MIN_FRAME_HZ)
            n = max(1, int(np.ceil(self.duration * self.frame_hz - 1e-6)))
            self.frame_t = np.arange(n) / self.frame_hz
        self.sound_t: np.ndarray = np.zeros(0)
        if auditory is not None:
            self.sound_t = np.zeros(1)
            if fill and auditory.duration_s > 0:
                n = max(1, int(np.floor(self.duration / auditory.duration_s + 1e-6)))
                self.sound_t = np.arange(n) * auditory.duration_s

    @classmethod
    def make(
        cls,
        visual: VisualData | None,
        auditory: AuditoryData | None,
        kinetic: KineticData | None,
        *,
        control_hz: float,
        fill: bool = False,
    ) -> _Plan:
        if visual is None and auditory is None and kinetic is None:
            raise ValidationError(
                "play: nothing to play; give a visual, auditory or kinetic behavior"
            )
        if visual is not None:
            f = np.asarray(visual.frames)
            if f.ndim != 4 or f.shape[-1] != 3 or f.dtype != np.uint8 or len(f) == 0:
                raise ValidationError(
                    f"visual frames: expected (T, H, W, 3) uint8, got {f.shape} {f.dtype}"
                )
            if not (visual.fps > 0):
                raise ValidationError(f"visual fps: expected a positive rate, got {visual.fps!r}")
        if auditory is not None:
            w = np.asarray(auditory.waveform)
            if w.ndim != 1 or not (auditory.sample_rate > 0):
                raise ValidationError(
                    f"auditory: expected a (N,) waveform and a positive sample rate, got {w.shape}, "
                    f"{auditory.sample_rate!r}"
                )
        return cls(visual, auditory, kinetic, control_hz=control_hz, fill=fill)

    def commanded(self) -> np.ndarray:
        """(K, 3) targets at ``joint_t``: the movement (held at its end), or neutral."""

        if self.kinetic is None:
            return np.tile(JOINT_NEUTRAL, (len(self.joint_t), 1)).astype(np.float64)
        t = self.joint_t
        span = float(self.kin_t[-1])
        if self.fill and span > 0:
            t = np.where(t > span + 1e-9, np.mod(t, span), t)
        return np.column_stack([np.interp(t, self.kin_t, self.kin_q[:, j]) for j in range(3)])

    def info(self, *, loop: bool) -> dict:
        return {
            "duration_s": self.duration,
            "control_hz": self.control_hz,
            "frame_hz": self.frame_hz,
            "loop": loop,
            "has_visual": self.visual is not None,
            "has_auditory": self.auditory is not None,
            "has_kinetic": self.kinetic is not None,
            "fill": self.fill,
        }
