"""Small fixtures of the learning tests: tiny kinetic / visual / auditory item tables."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pytest
import torch

from kuri_customizer.errors import NotFoundError
from kuri_customizer.learning.features.inputs import InputTable
from kuri_customizer.learning.features.triplets import IndexedSet
from kuri_customizer.library.records import Behavior, KineticData
from kuri_customizer.names import BehaviorRef, Modality

torch.set_num_threads(1)


def tiny_table(modality: Modality, n: int = 48, seed: int = 0) -> InputTable:
    """Random encoder inputs of ``n`` items (right shapes, no rendering)."""
    from kuri_customizer.learning.features.encoders import INPUT_SHAPES

    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, *INPUT_SHAPES[modality])).astype(np.float16)
    refs = tuple(BehaviorRef.builtin(modality, i) for i in range(n))
    return InputTable(modality, refs, x, "test")


def preference_sets(
    table: InputTable, n_sets: int, *, users: int = 4, size: int = 12, tried: int = 3, seed: int = 1
) -> list[IndexedSet]:
    """Sets whose tried items are those with the largest mean input (a learnable taste)."""
    rng = np.random.default_rng(seed)
    score = table.x.reshape(len(table.x), -1).astype(np.float32).mean(1)
    out = []
    for k in range(n_sets):
        opts = rng.choice(len(table.x), size, replace=False)
        order = opts[np.argsort(-score[opts])]
        out.append(IndexedSet(np.sort(order[:tried]), np.sort(order[tried:]), f"u{k % users}"))
    return out


@pytest.fixture
def kinetic_table() -> InputTable:
    return tiny_table(Modality.KINETIC)


class FakeLibrary:
    """A :class:`~kuri_customizer.library.protocols.LibraryReader` (what the learning layer
    reads) over random kinetic movements, with no builtin source (no shipped model fits)."""

    def __init__(self, n: int = 40, seed: int = 0, version: str = "fake-1") -> None:
        rng = np.random.default_rng(seed)
        self._data = {
            BehaviorRef.builtin(Modality.KINETIC, i): KineticData(
                np.clip(rng.normal(0, 0.3, (50, 3)), -0.15, 0.28), rate=9.8
            )
            for i in range(n)
        }
        self.version = version
        self.loads = 0

    def refs(self, modality: Modality | str, *, collection: str | None = None) -> list[BehaviorRef]:
        return [r for r in self._data if r.modality.value == Modality(modality).value]

    def get(self, ref: BehaviorRef | str) -> Behavior:
        r = BehaviorRef.parse(ref)
        if r not in self._data:
            raise NotFoundError(f"behavior {r}: not in the fake library")
        return Behavior(
            ref=r, name=f"move {r.id}", tags=("kinetic",), description="", source="test"
        )

    def get_many(self, refs: Iterable[BehaviorRef | str]) -> list[Behavior]:
        return [self.get(r) for r in refs]

    def load(self, ref: BehaviorRef | str) -> KineticData:
        self.loads += 1
        return self._data[BehaviorRef.parse(ref)]

    def source_version(self, collection: str, modality: Modality | str) -> str | None:
        return None


@pytest.fixture
def fake_lib() -> FakeLibrary:
    return FakeLibrary()
