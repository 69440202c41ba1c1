"""Small fixtures of the learning tests: tiny kinetic / visual / auditory item tables."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from kuri_customizer.learning.inputs import InputTable
from kuri_customizer.learning.triplets import IndexedSet
from kuri_customizer.names import BehaviorRef, Modality

torch.set_num_threads(1)


def tiny_table(modality: Modality, n: int = 48, seed: int = 0) -> InputTable:
    """Random encoder inputs of ``n`` items (right shapes, no rendering)."""
    from kuri_customizer.learning.encoders import INPUT_SHAPES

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
    """The slice of the library API the learning layer uses, over random kinetic movements."""

    def __init__(self, n: int = 40, seed: int = 0, version: str = "fake-1") -> None:
        from kuri_customizer.library.records import KineticData

        rng = np.random.default_rng(seed)
        self._data = {
            BehaviorRef.builtin(Modality.KINETIC, i): KineticData(
                np.clip(rng.normal(0, 0.3, (50, 3)), -0.15, 0.28), rate=9.8
            )
            for i in range(n)
        }
        self.version = version
        self.loads = 0

    def refs(self, modality, *, collection=None):  # noqa: ANN001, ANN201
        return [r for r in self._data if r.modality.value == Modality(modality).value]

    def load(self, ref):  # noqa: ANN001, ANN201
        self.loads += 1
        return self._data[BehaviorRef.parse(ref)]


@pytest.fixture
def fake_lib() -> FakeLibrary:
    return FakeLibrary()
