"""What the signal player hands to whoever renders a signal (the viser scene, a recorder, a ROS
bridge). An output is not a simulation backend: it only receives what the player does."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from kuri_customizer.library.records import AuditoryData


class PlayerOutput(Protocol):
    """Receives the events of one playback; every time is seconds on the player's clock
    (``time.perf_counter()`` based, 0 at the start of the playback)."""

    def on_start(self, info: dict) -> None:
        """A playback begins; ``info`` holds the refs/durations of what plays."""
        ...

    def on_joints(self, t: float, commanded: np.ndarray, executed: np.ndarray) -> None:
        """A control tick: commanded and executed [pan, tilt, eyelids], radians, shape (3,)."""
        ...

    def on_frame(self, t: float, index: int, frame: np.ndarray) -> None:
        """Screen frame ``index`` (H, W, 3) uint8 is to be shown now."""
        ...

    def on_sound(self, t: float, sound: AuditoryData) -> float | None:
        """The sound is to start now; return the time the sink reports it actually started
        (player clock), or None if this output plays no sound."""
        ...

    def on_stop(self, t: float, reason: str) -> None:
        """The playback ended (``finished``, ``stopped`` or ``error: ...``)."""
        ...


class SoundStartListener(Protocol):
    """Optional extra of an output (the recorder has it): told when a sink reported that the
    sound actually started. The player calls it, after ``on_sound``, on every output that has
    an ``on_sound_started`` method; outputs without it are unaffected."""

    def on_sound_started(self, t: float, sink: str) -> None:
        """Sink ``sink`` (its class name) reported the sound started at ``t`` (player clock)."""
        ...
