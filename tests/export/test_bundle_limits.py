"""Bundles over a limit of docs/deployment.md are refused before decoding, with one line
naming the file (issue 15, "Unbounded resources" and "Hangs": FIFO, symlink loop)."""

from __future__ import annotations

import threading
import tracemalloc
from pathlib import Path

import pytest

from kuri_customizer.errors import KuriError
from kuri_customizer.export.bundle import load_bundle_signal
from kuri_customizer.export.tampered import base_files, make_corpus
from kuri_customizer.export.userdata import import_signals
from kuri_customizer.export.validate import validate_bundle


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("tampered")
    return {c.name: c for c in make_corpus(root, full=False)}


CASE_NAMES = [
    "wav-member-over-64MiB",
    "wav-member-ratio-over-100x",
    "signals-json-over-1MiB-zip",
    "signals-json-over-1MiB-folder",
    "gif-over-300-frames",
    "frames-list-repeated",
    "frames-list-duplicate",
    "png-over-1024px",
    "sound-over-60s",
    "wav-file-over-60s",
    "wav-sample-rate-100Hz",
    "movement-over-120s",
    "movement-csv-is-a-fifo",
    "movement-csv-symlink-loop",
]


def _bounded(fn, timeout_s: float = 20.0):
    """Run ``fn`` in a thread; fail (instead of hanging the suite) if it blocks."""
    out: dict = {}

    def run() -> None:
        try:
            out["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            out["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(timeout_s)
    assert not t.is_alive(), f"blocked for more than {timeout_s} s"
    return out


def test_corpus_has_every_case(corpus: dict) -> None:
    assert sorted(corpus) == sorted(CASE_NAMES)


def test_base_bundle_is_valid(tmp_path: Path) -> None:
    from kuri_customizer.export.bundle import write_bundle_files

    path = write_bundle_files(base_files(), tmp_path / "base")
    assert [p for p in validate_bundle(path) if p.is_error] == []
    visual, auditory, kinetic = load_bundle_signal(path, "idle")
    assert visual is not None and auditory is not None and kinetic is not None


@pytest.mark.parametrize("name", CASE_NAMES)
def test_validate_refuses_with_one_line_naming_the_file(corpus: dict, name: str) -> None:
    case = corpus[name]
    tracemalloc.start()
    try:
        out = _bounded(lambda: validate_bundle(case.path))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    errors = [p for p in out["value"] if p.is_error]
    assert errors, f"{name}: accepted"
    assert any(case.expect in str(p) for p in errors), [str(p) for p in errors]
    assert all("\n" not in str(p) for p in errors)
    assert not any("could not be checked" in str(p) for p in errors)  # no unexpected exception
    assert peak < 100 << 20, f"{name}: {peak / 2**20:.0f} MiB traced"


@pytest.mark.parametrize("name", [n for n in CASE_NAMES if n != "gif-over-300-frames"])
def test_load_for_play_refuses(corpus: dict, name: str) -> None:
    """What ``play --config`` reads (the PNG frames, WAV, CSV; it never decodes the GIF)."""
    case = corpus[name]
    out = _bounded(lambda: load_bundle_signal(case.path, "idle"))
    exc = out.get("error")
    assert isinstance(exc, KuriError), f"{name}: {out}"
    assert case.expect in str(exc) and "\n" not in str(exc)


@pytest.mark.parametrize(
    "name", ["signals-json-over-1MiB-zip", "signals-json-over-1MiB-folder", "frames-list-repeated"]
)
def test_import_signals_refuses(corpus: dict, name: str, tmp_path: Path) -> None:
    with pytest.raises(KuriError, match="signals.json|frames"):
        import_signals(tmp_path / "home", corpus[name].path, "alice")
