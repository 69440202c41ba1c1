"""The background trainer: never blocks, swaps only when validated, bumps the version, refreshes
the embeddings; plus the pipeline on logged (local) sets."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.errors import KuriError
from kuri_customizer.learning.features import embeddings as emb
from kuri_customizer.learning.features.encoders import make_net
from kuri_customizer.learning.features.inputs import library_inputs
from kuri_customizer.learning.features.models import current_version, save_model
from kuri_customizer.learning.features.pipeline import train_model
from kuri_customizer.learning.features.worker import BackgroundTrainer, RetrainEvent
from kuri_customizer.names import Modality, Signal
from kuri_customizer.store import Store

from .conftest import FakeLibrary

POP = "population.kinetic.all.clea.d8"


def log_user(root: Path, lib: FakeLibrary, user: str, n_sets: int, seed: int) -> None:
    """A user who tries the items with the largest mean pan/tilt/eyelid input."""
    table = library_inputs(root, lib, Modality.KINETIC)
    score = table.x.astype(np.float32).reshape(len(table.x), -1).mean(1)
    rng = np.random.default_rng(seed)
    with Store.open(root) as store:
        for _ in range(n_sets):
            opts = rng.choice(len(table.refs), 10, replace=False)
            pid = store.log_presented(
                user, Signal.IDLE, Modality.KINETIC, [table.refs[i] for i in opts], context="search"
            )
            for i in opts[np.argsort(-score[opts])[:3]]:
                store.log_try(user, pid, table.refs[i])


def test_swap_version_and_refreshed_embeddings(tmp_path: Path) -> None:
    emb.clear_memory_cache()
    lib = FakeLibrary(n=60)
    save_model(tmp_path, make_net(Modality.KINETIC, 8, "clea", seed=0), {"name": POP})
    log_user(tmp_path, lib, "alice", 30, seed=1)
    _, before = emb.library_embeddings(tmp_path, lib, Modality.KINETIC, user="alice")
    swaps: list[RetrainEvent] = []
    trainer = BackgroundTrainer(tmp_path, lib, every=10, epochs=25, on_swap=swaps.append)
    try:
        t0 = time.perf_counter()
        queued = [trainer.notify("alice", Modality.KINETIC) for _ in range(10)]
        assert time.perf_counter() - t0 < 0.5  # the caller never waits for training
        assert queued == [False] * 9 + [True]
        assert trainer.wait(timeout=300)
    finally:
        trainer.close()
    assert not trainer.errors
    (event,) = trainer.events
    assert event.swapped and swaps == [event], event.reason
    assert event.new_acc >= event.old_acc
    name = "user-alice.kinetic.all.clea.d8"
    assert event.model.name == name and current_version(tmp_path, name) == 1
    assert event.model.meta["init"].startswith(POP)
    refs, after = emb.library_embeddings(tmp_path, lib, Modality.KINETIC, user="alice")
    table = library_inputs(tmp_path, lib, Modality.KINETIC)
    assert np.allclose(after, event.model.embed(table.x), atol=1e-6)
    assert not np.allclose(before, after)
    # the population model is untouched and still what others get
    assert emb.default_model(tmp_path, lib, Modality.KINETIC, user="bob").name == POP


def test_no_swap_when_not_better_or_too_little(tmp_path: Path) -> None:
    lib = FakeLibrary(n=30)
    save_model(tmp_path, make_net(Modality.KINETIC, 8, "clea", seed=0), {"name": POP})
    trainer = BackgroundTrainer(tmp_path, lib, every=1, epochs=0)
    try:
        trainer.notify("carol", "kinetic")  # nothing logged yet
        assert trainer.wait(timeout=60)
        log_user(tmp_path, lib, "carol", 8, seed=2)
        trainer.request("carol", Modality.KINETIC)
        assert trainer.wait(timeout=60)
    finally:
        trainer.close()
    first, second = trainer.events
    assert not first.swapped and "usable sets" in first.reason
    assert not second.swapped and second.model.name == POP  # 0 epochs: nothing changed
    assert current_version(tmp_path, "user-carol.kinetic.all.clea.d8") is None


def test_pipeline_on_local_sets(tmp_path: Path) -> None:
    lib = FakeLibrary(n=50)
    for k, user in enumerate(("ann", "ben", "cat", "dan")):
        log_user(tmp_path, lib, user, 6, seed=10 + k)
    model, summary = train_model(
        tmp_path, lib, modality=Modality.KINETIC, method="clea+ae", dim=8, source="local", epochs=3, seed=0,
    )  # fmt: skip
    assert summary["name"] == "population.kinetic.all.clea+ae.d8" and summary["version"] == 1
    assert summary["sets"] == {
        "total": 24,
        "train": 18,
        "val": 6,
        "unusable": 0,
        "options_not_in_library": 0,
    }
    assert len(summary["held_out_users"]) == 1
    meta = model.meta
    for key in (
        "method",
        "modality",
        "signal",
        "dim",
        "data_fingerprint",
        "library_version",
        "metrics",
    ):
        assert key in meta
    assert len(meta["metrics"]["history"]) == 4
    personal, s2 = train_model(
        tmp_path, lib, modality=Modality.KINETIC, dim=8, source="local", user="ann", epochs=2
    )
    assert personal.name == "user-ann.kinetic.all.clea.d8" and s2["sets"]["val"] >= 1
    with pytest.raises(KuriError, match="no presented set"):
        train_model(
            tmp_path, lib, modality=Modality.KINETIC, source="local", user="nobody", epochs=1
        )
    with pytest.raises(KuriError, match="--study"):
        train_model(tmp_path, lib, modality=Modality.KINETIC, source="study", epochs=1)
