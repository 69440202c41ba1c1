"""Fixtures of the app tests: a small in-memory library, a real store, a synchronous player.

The fake library follows the library contract of docs/architecture.md (search, get, load,
thumbnail, all_tags, count) over 150 behaviors per modality, so the app's controller and pages
can be tested without building the real library.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kuri_customizer.errors import NotFoundError
from kuri_customizer.library.records import (
    JOINT_NEUTRAL,
    AuditoryData,
    Behavior,
    KineticData,
    VisualData,
)
from kuri_customizer.names import MODALITIES, BehaviorRef, Modality, parse_modality

WORDS = ("heart", "star", "beep", "chirp", "nod", "shake", "bounce", "glow", "spin", "wave")


class FakeLibrary:
    """150 behaviors per modality named ``<word> <i>``, tagged with their word."""

    def __init__(self, root: Path, *, per_modality: int = 150) -> None:
        self.root = root
        self.behaviors: dict[BehaviorRef, Behavior] = {}
        for m in MODALITIES:
            for i in range(per_modality):
                word = WORDS[i % len(WORDS)]
                ref = BehaviorRef.builtin(m, i)
                self.behaviors[ref] = Behavior(
                    ref=ref,
                    name=f"{word} {i}",
                    tags=(word, m.value),
                    description=f"a {word} {m.value} behavior",
                    source="builtin",
                    duration_s=0.5,
                )

    def get(self, ref: Any) -> Behavior:
        ref = BehaviorRef.parse(ref)
        if ref not in self.behaviors:
            raise NotFoundError(f"behavior: no {ref}")
        return self.behaviors[ref]

    def search(self, query="", *, modality=None, tags=(), collection=None, limit=100):
        m = parse_modality(modality) if modality is not None else None
        words = [w for w in str(query).lower().split() if w]
        out = [
            b
            for b in self.behaviors.values()
            if (m is None or b.modality == m)
            and all(t in b.tags for t in tags)
            and all(any(w in t for t in b.tags) or w in b.name for w in words)
        ]
        return out[:limit]

    def all_tags(self, modality):
        m = parse_modality(modality)
        counts: dict[str, int] = {}
        for b in self.behaviors.values():
            if b.modality == m:
                for t in b.tags:
                    counts[t] = counts.get(t, 0) + 1
        return sorted(counts.items())

    def count(self, modality=None, *, collection=None) -> int:
        return sum(1 for r in self.behaviors if modality is None or r.modality == modality)

    def load(self, ref: Any):
        ref = BehaviorRef.parse(ref)
        rng = np.random.default_rng(ref.id)
        if ref.modality == Modality.VISUAL:
            frames = rng.integers(0, 255, size=(8, 32, 32, 3), dtype=np.uint8)
            return VisualData(frames, fps=16.0)
        if ref.modality == Modality.AUDITORY:
            t = np.arange(4000) / 8000.0
            return AuditoryData(
                (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), sample_rate=8000
            )
        traj = np.tile(JOINT_NEUTRAL, (10, 1))
        traj[:, 0] = np.linspace(0.0, 0.5, 10)
        return KineticData(traj, rate=20.0)

    def thumbnail(self, ref: Any) -> Path:
        from PIL import Image

        ref = BehaviorRef.parse(ref)
        path = self.root / f"{ref.modality.value}_{ref.id}.png"
        if not path.is_file():
            color = (ref.id * 37 % 255, ref.id * 91 % 255, 120)
            Image.new("RGB", (32, 32), color).save(path)
        return path


class SyncPlayer:
    """A player that runs a playback at once on the caller's thread (no physics)."""

    def __init__(self, outputs: list[Any]) -> None:
        self.outputs = list(outputs)
        self.plays: list[dict] = []
        self.stops = 0
        self._lock = threading.Lock()

    def play(self, visual=None, auditory=None, kinetic=None, loop=False, info=None, **opts) -> None:
        with self._lock:
            self.plays.append(
                {"visual": visual, "auditory": auditory, "kinetic": kinetic, "loop": loop, **opts}
            )
            info = dict(info or {})
            for o in self.outputs:
                o.on_start(info)
            if auditory is not None:
                for o in self.outputs:
                    o.on_sound(0.0, auditory)
            if visual is not None:
                for i, frame in enumerate(visual.frames):
                    for o in self.outputs:
                        o.on_frame(i / visual.fps, i, frame)
            if kinetic is not None:
                for t, q in zip(kinetic.t, kinetic.trajectory, strict=True):
                    for o in self.outputs:
                        o.on_joints(float(t), q, q)
            for o in self.outputs:
                o.on_stop(0.5, "finished")

    def stop(self) -> None:
        self.stops += 1


@pytest.fixture
def fake_services(tmp_path: Path):
    """Services over a fake library, a real store in ``tmp_path`` and a synchronous player."""
    from kuri_customizer.app.services import Services
    from kuri_customizer.store import Store

    thumbs = tmp_path / "thumbs"
    thumbs.mkdir()
    store = Store.open(tmp_path / "home")
    services = Services(
        tmp_path / "home",
        library=FakeLibrary(thumbs),
        store=store,
        player_factory=SyncPlayer,
        learning=False,
    )
    yield services
    store.close()


def wait_for(
    predicate: Callable[[], Any],
    timeout: float = 20.0,
    *,
    interval: float = 0.05,
    what: str = "condition",
) -> Any:
    """Poll ``predicate`` until it returns something truthy (returned), or fail after
    ``timeout`` seconds (generous: CI machines are busy)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out waiting for {what}")
