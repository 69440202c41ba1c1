"""A tiny in-memory stand-in for the behavior library (get / load / version), for export tests."""

from __future__ import annotations

import numpy as np

from kuri_customizer.errors import NotFoundError
from kuri_customizer.library.records import AuditoryData, Behavior, KineticData, VisualData
from kuri_customizer.names import BehaviorRef, Modality


def visual_data(seed: int = 0, *, frames: int = 4, size: int = 16) -> VisualData:
    """A small animation: (frames, size, size, 3) uint8 at 8 fps."""
    rng = np.random.default_rng(seed)
    return VisualData(frames=rng.integers(0, 256, (frames, size, size, 3), dtype=np.uint8), fps=8.0)


def auditory_data(seed: int = 0, *, seconds: float = 0.25, rate: int = 16000) -> AuditoryData:
    """A short tone with a little noise, float32."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate)) / rate
    wave = 0.5 * np.sin(2 * np.pi * (300 + 50 * seed) * t) + 0.01 * rng.standard_normal(len(t))
    return AuditoryData(waveform=wave.astype(np.float32), sample_rate=rate)


def kinetic_data(seed: int = 0, *, fast: bool = False) -> KineticData:
    """The study's layout (50 samples over 5 s); ``fast`` exceeds the pan velocity limit."""
    t = np.linspace(0.0, 5.0, 50)
    amp = 0.7 if fast else 0.3
    freq = 3.0 if fast else 0.4
    pan = amp * np.sin(2 * np.pi * freq * t / 5.0 * (1 + seed % 3))
    tilt = -0.2 * np.sin(np.pi * t / 5.0)
    lids = 0.1 + 0.05 * np.sin(np.pi * t / 2.5)
    return KineticData(trajectory=np.stack([pan, tilt, lids], axis=1), rate=49 / 5.0)


class FakeLibrary:
    """Every builtin ref with id < 1000 exists; ids >= 1000 are unknown."""

    version = "fake-library-1"

    def __init__(self) -> None:
        self.loads = 0

    def get(self, ref: BehaviorRef | str) -> Behavior:
        r = BehaviorRef.parse(ref)
        if r.id >= 1000:
            raise NotFoundError(f"behavior {r}: not in the library")
        return Behavior(
            ref=r,
            name=f"{r.modality.value} {r.id}",
            tags=(r.modality.value, f"tag{r.id % 3}"),
            description=f"fake {r}",
            source="builtin",
        )

    def load(self, ref: BehaviorRef | str) -> VisualData | AuditoryData | KineticData:
        r = BehaviorRef.parse(ref)
        self.get(r)
        self.loads += 1
        if r.modality is Modality.VISUAL:
            return visual_data(r.id)
        if r.modality is Modality.AUDITORY:
            return auditory_data(r.id)
        return kinetic_data(r.id, fast=r.id % 2 == 1)
