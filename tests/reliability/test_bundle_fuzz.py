"""Seeded bundle fuzzing (a reduced count; benchmarks/bench_reliability.py runs 10,000)."""

from __future__ import annotations

from pathlib import Path

from kuri_customizer.export.validate import validate_bundle
from tests.harness.bundle_fuzz import fuzz_bundle, make_sample_bundle


def test_sample_bundle_is_valid(tmp_path: Path) -> None:
    bundle = make_sample_bundle(tmp_path / "b")
    assert not [p for p in validate_bundle(bundle) if p.is_error]


def test_fuzzed_bundles_never_crash_the_validator(tmp_path: Path) -> None:
    bundle = make_sample_bundle(tmp_path / "b")
    before = sorted((p.name, p.read_bytes()) for p in bundle.rglob("*") if p.is_file())
    report = fuzz_bundle(bundle, cases=400, seed=7)
    assert report.cases == 400
    assert report.unexpected == 0, report.examples
    assert report.multiline == 0
    assert report.rejected > 300  # nearly every mutation is caught as an error
    after = sorted((p.name, p.read_bytes()) for p in bundle.rglob("*") if p.is_file())
    assert before == after  # the fuzzer worked on a copy
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]
