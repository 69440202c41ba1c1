"""DDP over 2 processes (gloo, CPU) ends with the parameters of one process."""

from __future__ import annotations

from typing import Any

import torch

from kuri_customizer.learning.features.train import TrainConfig, train
from kuri_customizer.names import Modality

from .conftest import preference_sets, tiny_table


def test_two_processes_match_one() -> None:
    table = tiny_table(Modality.KINETIC, n=32)
    sets = preference_sets(table, 20, users=4)
    base: dict[str, Any] = dict(
        method="clea+vae", dim=8, epochs=3, batch_size=8, seed=11, patience=0
    )
    one = train(TrainConfig(Modality.KINETIC, nproc=1, **base), table.x, sets[:16], sets[16:])
    seen: list[int] = []
    two = train(
        TrainConfig(Modality.KINETIC, nproc=2, **base), table.x, sets[:16], sets[16:],
        progress=lambda e, n, m: seen.append(e),
    )  # fmt: skip
    assert one.steps == two.steps > 0
    assert seen == [0, 1, 2, 3]
    for (k, a), b in zip(one.net.state_dict().items(), two.net.state_dict().values(), strict=True):
        assert torch.allclose(a, b, atol=1e-5, rtol=1e-4), k
    assert abs(one.history[-1]["val_acc"] - two.history[-1]["val_acc"]) < 1e-9
