"""Model files, input caches, library embeddings and the pipeline on a fake library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.learning.features import embeddings as emb
from kuri_customizer.learning.features.encoders import make_net
from kuri_customizer.learning.features.inputs import library_inputs, log_mel, visual_input
from kuri_customizer.learning.features.models import (
    current_version,
    list_models,
    load_model,
    save_model,
    versions,
)
from kuri_customizer.library.records import VisualData
from kuri_customizer.names import Modality

from .conftest import FakeLibrary


def test_inputs_cached_by_library_version(tmp_path: Path, fake_lib: FakeLibrary) -> None:
    t1 = library_inputs(tmp_path, fake_lib, Modality.KINETIC)
    assert t1.x.shape == (40, 50, 3) and t1.x.dtype == np.float16
    assert np.abs(t1.x).max() <= 1.0 + 1e-3
    loads = fake_lib.loads
    t2 = library_inputs(tmp_path, fake_lib, Modality.KINETIC)
    assert fake_lib.loads == loads and t2.refs == t1.refs  # no re-render
    fake_lib.version = "fake-2"
    library_inputs(tmp_path, fake_lib, Modality.KINETIC)
    assert fake_lib.loads == loads + 40


def test_preprocessing_shapes() -> None:
    sr = 16000
    t = np.arange(sr) / sr
    mel = log_mel(np.sin(2 * np.pi * 880 * t).astype(np.float32), sr)
    assert mel.shape == (64, 64) and mel.min() >= 0.0 and mel.max() <= 1.0
    assert mel[:, :12].mean() > mel[:, 20:].mean()  # 1 s of sound, then silence
    frames = np.zeros((12, 64, 64, 3), dtype=np.uint8)
    frames[6:, :, :, 0] = 255
    v = visual_input(VisualData(frames, fps=12))
    assert v.shape == (12, 32, 32) and v[0].max() == 0.0 and v[9].min() == 1.0


def test_versions_and_atomic_current(tmp_path: Path) -> None:
    net = make_net(Modality.KINETIC, 8, "clea", seed=0)
    name = "population.kinetic.all.clea.d8"
    m1 = save_model(tmp_path, net, {"name": name, "metrics": {"val_acc": 0.6}})
    m2 = save_model(tmp_path, make_net(Modality.KINETIC, 8, "clea", seed=1), {"name": name})
    assert (m1.version, m2.version) == (1, 2) and versions(tmp_path, name) == [1, 2]
    assert m2.path is not None
    assert current_version(tmp_path, name) == 2 and m1.key != m2.key
    assert load_model(tmp_path, name).version == 2
    assert (
        load_model(tmp_path, f"{name}@1").version == 1
        and load_model(tmp_path, f"{name}@v1").meta["metrics"]["val_acc"] == 0.6
    )
    # a run that died before its rename leaves only a temp file: version 2 stays current
    (m2.path.parent / ".v0003.pt.123.tmp").write_bytes(b"partial")
    assert load_model(tmp_path, name).version == 2
    assert [r["name"] for r in list_models(tmp_path)] == [name]
    with pytest.raises(NotFoundError):
        load_model(tmp_path, "population.kinetic.all.ae.d8")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not torch")
    with pytest.raises(ValidationError, match="bad.pt"):
        load_model(tmp_path, bad)
    (m2.path.parent / "current.json").write_text(json.dumps({"version": "x"}))
    with pytest.raises(ValidationError, match="current.json"):
        current_version(tmp_path, name)


def test_library_embeddings_cached_and_refreshed(tmp_path: Path, fake_lib: FakeLibrary) -> None:
    emb.clear_memory_cache()
    name = "population.kinetic.all.clea.d8"
    save_model(tmp_path, make_net(Modality.KINETIC, 8, "clea", seed=0), {"name": name})
    refs, f1 = emb.library_embeddings(tmp_path, fake_lib, Modality.KINETIC)
    assert len(refs) == 40 and f1.shape == (40, 8) and f1.dtype == np.float32
    assert not f1.flags.writeable
    emb.clear_memory_cache()
    _, f1b = emb.library_embeddings(tmp_path, fake_lib, "kinetic")  # from the disk cache
    assert np.array_equal(f1, f1b)
    save_model(tmp_path, make_net(Modality.KINETIC, 8, "clea", seed=9), {"name": name})
    _, f2 = emb.library_embeddings(tmp_path, fake_lib, Modality.KINETIC)
    assert not np.allclose(f1, f2)  # the new version is embedded afresh
    _, f1c = emb.library_embeddings(tmp_path, fake_lib, Modality.KINETIC, model=f"{name}@1")
    assert np.array_equal(f1, f1c)


def test_default_model_prefers_user_then_population(tmp_path: Path, fake_lib: FakeLibrary) -> None:
    pop = "population.kinetic.all.clea.d8"
    save_model(tmp_path, make_net(Modality.KINETIC, 8, "clea", seed=0), {"name": pop})
    assert emb.default_model(tmp_path, fake_lib, Modality.KINETIC, user="bob").name == pop
    mine = "user-bob.kinetic.all.clea.d8"
    save_model(tmp_path, make_net(Modality.KINETIC, 8, "clea", seed=1), {"name": mine})
    assert emb.default_model(tmp_path, fake_lib, Modality.KINETIC, user="bob").name == mine
    assert emb.default_model(tmp_path, fake_lib, Modality.KINETIC, user="eve").name == pop


def test_pretrained_at_first_use(tmp_path: Path, fake_lib: FakeLibrary) -> None:
    from kuri_customizer.learning.features.pretrained import ensure_pretrained, pretrained_name

    m = ensure_pretrained(tmp_path, fake_lib, Modality.KINETIC, epochs=1)
    assert m.name == pretrained_name(Modality.KINETIC) and m.meta["method"] == "ae"
    assert ensure_pretrained(tmp_path, fake_lib, Modality.KINETIC).version == 1  # reused
    assert emb.default_model(tmp_path, fake_lib, Modality.KINETIC).name == m.name
