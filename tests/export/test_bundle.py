"""export_bundle → files on disk that match the schema, load back, and are written atomically."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from export_fakes import FakeLibrary, auditory_data, kinetic_data, visual_data

from kuri_customizer.errors import KuriError, NotFoundError, ValidationError
from kuri_customizer.export import media
from kuri_customizer.export.bundle import bundle_gif, export_bundle, load_bundle_signal
from kuri_customizer.export.schema import load_schema
from kuri_customizer.export.userdata import import_signals
from kuri_customizer.export.validate import validate_bundle
from kuri_customizer.library.records import AuditoryData, KineticData, VisualData
from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.store import Store

REPO = Path(__file__).resolve().parents[2]


def test_signals_json_matches_schema_and_choices(bundle: Path) -> None:
    doc = json.loads((bundle / "signals.json").read_text())
    jsonschema.validate(doc, load_schema())
    assert doc["schema_version"] == 1 and doc["user"] == "alice"
    assert doc["library_version"] == "fake-library-1"
    sig = doc["signals"]
    assert sig["idle"]["visual"]["ref"] == "visual:3"
    assert sig["idle"]["visual"]["tags"] == ["visual", "tag0"]
    assert sig["searching"]["auditory"] is None
    assert sig["has_item"]["visual"] is None and sig["has_info"]["kinetic"] is None
    for entry in (sig["idle"]["visual"], sig["idle"]["auditory"], sig["idle"]["kinetic"]):
        files = entry["files"]
        for name in [v for v in files.values() if isinstance(v, str)] + files.get("frames", []):
            assert (bundle / name).is_file(), name
    assert validate_bundle(bundle) == [] or all(not p.is_error for p in validate_bundle(bundle))


def test_schema_in_docs_is_the_packaged_one() -> None:
    docs = REPO / "docs" / "signals.schema.json"
    assert json.loads(docs.read_text()) == load_schema()


def test_shared_behavior_written_once(bundle: Path) -> None:
    gifs = list(bundle.glob("assets/visual/*/animation.gif"))
    assert [g.parent.name for g in gifs] == ["visual_3"]


def test_round_trip_data(bundle: Path) -> None:
    visual, auditory, kinetic = load_bundle_signal(bundle, "idle")
    assert visual is not None and auditory is not None and kinetic is not None
    np.testing.assert_array_equal(visual.frames, visual_data(3).frames)  # lossless PNGs
    assert visual.fps == 8.0
    ref = auditory_data(2)
    assert auditory.sample_rate == ref.sample_rate
    np.testing.assert_allclose(auditory.waveform, ref.waveform, atol=1 / 16000)
    src = kinetic_data(4)
    np.testing.assert_allclose(kinetic.trajectory, src.trajectory, atol=1e-6)
    np.testing.assert_allclose(kinetic.t, src.t, atol=1e-6)
    v, a, k = load_bundle_signal(bundle, "has-info")
    assert v is None and a is None and k is None
    gif = bundle_gif(bundle, "idle")
    assert gif is not None and media.read_gif(gif, where="gif").shape == (4, 16, 16, 3)


def test_webm_written_when_opencv_can(bundle: Path) -> None:
    webm = list(bundle.glob("assets/visual/*/animation.webm"))
    assert bool(webm) == (media.webm_codec() is not None)
    if webm:
        import cv2

        cap = cv2.VideoCapture(str(webm[0]))
        n = 0
        while cap.read()[0]:
            n += 1
        assert n == 4


def test_zip_bundle(home: Path, tmp_path: Path, fake_library: FakeLibrary) -> None:
    out = export_bundle(home, "alice", tmp_path / "b.zip", zip=True, library=fake_library)
    assert zipfile.is_zipfile(out)
    assert not [p for p in validate_bundle(out) if p.is_error]
    _, _, kinetic = load_bundle_signal(out, "searching")
    assert kinetic is not None and kinetic.trajectory.shape == (50, 3)


class FailingLibrary(FakeLibrary):
    def load(self, ref: BehaviorRef | str) -> VisualData | AuditoryData | KineticData:
        if self.loads >= 2:
            raise KuriError(f"{ref}: decoder exploded")
        return super().load(ref)


def test_no_partial_bundle_on_failure(home: Path, tmp_path: Path) -> None:
    target = tmp_path / "bundle"
    with pytest.raises(KuriError, match="decoder exploded"):
        export_bundle(home, "alice", target, library=FailingLibrary())
    assert not target.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["home"]


def test_failed_export_keeps_previous_bundle(home: Path, tmp_path: Path) -> None:
    target = tmp_path / "bundle"
    export_bundle(home, "alice", target, library=FakeLibrary())
    before = (target / "signals.json").read_bytes()
    with Store.open(home) as store:
        store.finalize("alice", "has_info", "visual", "visual:5000")  # not in the library
    with pytest.raises(NotFoundError, match="visual:5000"):
        export_bundle(home, "alice", target, library=FakeLibrary())
    assert (target / "signals.json").read_bytes() == before
    with Store.open(home) as store:
        store.finalize("alice", "has_info", "visual", "visual:7")
    export_bundle(home, "alice", target, library=FakeLibrary())
    doc = json.loads((target / "signals.json").read_text())
    assert doc["signals"]["has_info"]["visual"]["ref"] == "visual:7"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle", "home"]


def test_refuses_to_replace_a_foreign_folder(home: Path, tmp_path: Path) -> None:
    target = tmp_path / "photos"
    target.mkdir()
    (target / "cat.jpg").write_bytes(b"x")
    with pytest.raises(KuriError, match="not a bundle"):
        export_bundle(home, "alice", target, library=FakeLibrary())
    assert (target / "cat.jpg").exists()


def test_unknown_user(home: Path, tmp_path: Path) -> None:
    with pytest.raises(NotFoundError, match="bob"):
        export_bundle(home, "bob", tmp_path / "x", library=FakeLibrary())


def test_import_signals_round_trip(bundle: Path, tmp_path: Path) -> None:
    other = tmp_path / "other-home"
    choices = import_signals(other, bundle, "carol")
    assert choices[Signal.IDLE][Modality.KINETIC] == BehaviorRef.parse("kinetic:4")
    with Store.open(other) as store:
        final = store.final_signals("carol")
    with Store.open(bundle.parent / "home") as store:
        original = store.final_signals("alice")
    # Every pair the original set comes back; pairs never set are imported as "none".
    for signal, per in original.items():
        for modality, ref in per.items():
            assert final[signal][modality] == ref
    assert final[Signal.HAS_INFO] == {m: None for m in Modality}


def test_import_rejects_malformed(tmp_path: Path) -> None:
    bad = tmp_path / "signals.json"
    bad.write_text('{"schema_version": 1, "signals": {}}')
    with pytest.raises(ValidationError, match="signals.json"):
        import_signals(tmp_path / "h", bad, "u")
    with pytest.raises(NotFoundError):
        import_signals(tmp_path / "h", tmp_path / "nothing-here", "u")
