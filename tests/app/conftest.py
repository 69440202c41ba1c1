"""Fixtures of the app tests: a small in-memory library, a real store, a synchronous player.

The fake library is a :class:`~kuri_customizer.library.protocols.LibraryCatalog` over 150
behaviors per modality and the player a :class:`~kuri_customizer.robot.player.Player`, so the
app's controller and pages can be tested without building the real library or a physics backend.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from kuri_customizer.errors import NotFoundError
from kuri_customizer.library.protocols import LibraryCatalog
from kuri_customizer.library.records import (
    JOINT_NEUTRAL,
    AuditoryData,
    Behavior,
    BehaviorData,
    KineticData,
    VisualData,
)
from kuri_customizer.names import BUILTIN, MODALITIES, BehaviorRef, Modality, parse_modality
from kuri_customizer.robot.outputs import PlayerOutput
from kuri_customizer.robot.player import Player

if TYPE_CHECKING:
    from kuri_customizer.app.services import Services

WORDS = ("heart", "star", "beep", "chirp", "nod", "shake", "bounce", "glow", "spin", "wave")


class FakeLibrary(LibraryCatalog):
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

    @property
    def version(self) -> str:
        return "fake-app-library-1"

    def get(self, ref: BehaviorRef | str) -> Behavior:
        r = BehaviorRef.parse(ref)
        if r not in self.behaviors:
            raise NotFoundError(f"behavior: no {r}")
        return self.behaviors[r]

    def get_many(self, refs: Iterable[BehaviorRef | str]) -> list[Behavior]:
        return [self.get(r) for r in refs]

    def refs(self, modality: Modality | str, *, collection: str | None = None) -> list[BehaviorRef]:
        m = parse_modality(modality)
        return [r for r in self.behaviors if r.modality == m and collection in (None, BUILTIN)]

    def source_version(self, collection: str, modality: Modality | str) -> str | None:
        return self.version if collection == BUILTIN else None

    def collections(self) -> list[dict[str, Any]]:
        return [
            {"collection": BUILTIN, "modality": m.value, "count": len(self.refs(m))}
            for m in MODALITIES
        ]

    def search(
        self,
        query: str = "",
        *,
        modality: Modality | str | None = None,
        tags: Sequence[str] = (),
        collection: str | None = None,
        limit: int = 100,
    ) -> list[Behavior]:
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

    def all_tags(
        self, modality: Modality | str, *, collection: str | None = None
    ) -> list[tuple[str, int]]:
        m = parse_modality(modality)
        counts: dict[str, int] = {}
        for b in self.behaviors.values():
            if b.modality == m:
                for t in b.tags:
                    counts[t] = counts.get(t, 0) + 1
        return sorted(counts.items())

    def count(
        self, modality: Modality | str | None = None, *, collection: str | None = None
    ) -> int:
        return sum(1 for r in self.behaviors if modality is None or r.modality == modality)

    def load(self, ref: BehaviorRef | str) -> BehaviorData:
        r = BehaviorRef.parse(ref)
        rng = np.random.default_rng(r.id)
        if r.modality == Modality.VISUAL:
            frames = rng.integers(0, 255, size=(8, 32, 32, 3), dtype=np.uint8)
            return VisualData(frames, fps=16.0)
        if r.modality == Modality.AUDITORY:
            t = np.arange(4000) / 8000.0
            return AuditoryData(
                (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), sample_rate=8000
            )
        traj = np.tile(JOINT_NEUTRAL, (10, 1))
        traj[:, 0] = np.linspace(0.0, 0.5, 10)
        return KineticData(traj, rate=20.0)

    def thumbnail(self, ref: BehaviorRef | str) -> Path:
        from PIL import Image

        r = BehaviorRef.parse(ref)
        path = self.root / f"{r.modality.value}_{r.id}.png"
        if not path.is_file():
            color = (r.id * 37 % 255, r.id * 91 % 255, 120)
            Image.new("RGB", (32, 32), color).save(path)
        return path


class SyncPlayer(Player):
    """A player that runs a playback at once on the caller's thread (no physics)."""

    def __init__(self, outputs: list[PlayerOutput]) -> None:
        self.outputs = list(outputs)
        self.plays: list[dict] = []
        self.stops = 0
        self.closed = False
        self._lock = threading.Lock()

    def play(
        self,
        visual: VisualData | None = None,
        auditory: AuditoryData | None = None,
        kinetic: KineticData | None = None,
        loop: bool = False,
        info: dict | None = None,
        **opts: Any,
    ) -> None:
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

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def fake_services(tmp_path: Path) -> Iterator[Services]:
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
