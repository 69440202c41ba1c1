"""Fuzzing the media importers: hostile files are reported by name, never crash or hang.

The full count (≥ 1,000 files) runs in ``benchmarks/bench_fuzz_import.py``; here a reduced
corpus of every kind goes through the real importer and the ``library import`` command.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.names import BehaviorRef, Modality
from tests.harness.fuzz_media import (
    BYTE_MUTATIONS,
    KINDS,
    FuzzCase,
    generate_cases,
    generate_corpus,
    import_cases,
    valid_bytes,
)

N_TEST = 154  # 14 files of each of the 11 kinds
SEED = 1


def _digest(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode("utf-8", "surrogateescape"))
        h.update(p.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> list[FuzzCase]:
    return generate_cases(tmp_path_factory.mktemp("fuzz") / "corpus", N_TEST, seed=SEED)


def test_corpus_is_deterministic_per_seed(tmp_path: Path) -> None:
    a = generate_corpus(tmp_path / "a", 44, seed=7)
    b = generate_corpus(tmp_path / "b", 44, seed=7)
    c = generate_corpus(tmp_path / "c", 44, seed=8)
    assert [p.relative_to(tmp_path / "a") for p in a] == [p.relative_to(tmp_path / "b") for p in b]
    assert _digest(a) == _digest(b)
    assert _digest(a) != _digest(c)


def test_full_corpus_covers_every_kind_and_damage(tmp_path: Path) -> None:
    cases = generate_cases(tmp_path, 1100, seed=0)
    assert len(cases) == 1100 and all(c.path.is_file() for c in cases)
    assert len({c.path for c in cases}) == 1100
    kinds = Counter(c.kind for c in cases)
    assert set(kinds) == set(KINDS) and min(kinds.values()) == 100
    for kind in KINDS:
        muts = {c.mutation.split(":")[0] for c in cases if c.kind == kind}
        assert {"valid", *BYTE_MUTATIONS} <= muts, kind
    for extra in ("nan", "inf", "out_of_range", "wrong_columns", "non_utf8"):
        assert any(c.mutation == extra for c in cases), extra
    names = "".join(c.path.name for c in cases)
    for hostile in (" ", "ü", "..", "'", '"', "<script>"):
        assert hostile in names, hostile
    assert all(c.path.stat().st_size == 0 for c in cases if c.mutation == "zero_length")
    mislabelled = [c for c in cases if c.mutation.startswith("mislabelled:")]
    assert mislabelled and all(c.mutation.split(":")[1] != c.kind for c in mislabelled)


def test_valid_files_decode(corpus: list[FuzzCase], tmp_path: Path) -> None:
    from kuri_customizer.library.decode import decode_to

    for case in (c for c in corpus if c.mutation == "valid"):
        decoded = decode_to(case.path, case.modality, tmp_path / f"{case.kind}.npz")
        assert decoded.duration_s >= 0.0, case.path.name


def _snapshot(lib) -> tuple[dict[str, int], list[tuple]]:
    counts = {m.value: lib.count(m, collection="builtin") for m in Modality}
    recs = []
    for ref in ("kinetic:0", "kinetic:1337", "visual:3", "auditory:5"):
        b = lib.get(BehaviorRef.parse(ref))
        recs.append((str(b.ref), b.name, tuple(b.tags), b.description, b.source))
    return counts, recs


def test_fuzzed_import_reports_every_bad_file_and_keeps_the_library(
    fresh_home: Path, corpus: list[FuzzCase]
) -> None:
    from kuri_customizer.library import Library

    with Library(fresh_home) as lib:
        before = _snapshot(lib)
        version = lib.version
        outcomes, extra = import_cases(lib, corpus, collection="fuzz", timeout_s=10.0)
        after = _snapshot(lib)
        assert before == after
        assert lib.version != version  # the collection changed the fingerprint, nothing else
        assert extra == []
        assert len(outcomes) == len(corpus)
        assert [o for o in outcomes if o.hang] == []
        for o in outcomes:
            assert o.as_expected, (o.case.path.name, o.case.mutation, o.reason)
            if not o.imported:
                assert o.reason and not o.reason.startswith("(not "), o.case.path.name
                assert "\n" not in o.reason and "Traceback" not in o.reason
        imported = [o for o in outcomes if o.imported]
        assert sum(o.case.expect == "ok" for o in outcomes) <= len(imported)
        assert {o.case.kind for o in imported} == set(KINDS)
        assert lib.count(collection="fuzz") == len(imported)
        by_stem = {b.name: b for m in Modality for b in _all(lib, m)}
        for o in imported:
            assert o.case.path.stem in by_stem, o.case.path.name
        for m in Modality:
            for ref in lib.refs(m, collection="fuzz")[:5]:
                data = lib.load(ref)
                arr = getattr(
                    data, {"visual": "frames", "auditory": "waveform"}.get(m.value, "trajectory")
                )
                assert arr.size > 0 and np.all(np.isfinite(arr.astype(np.float64)))
    cache = (fresh_home / "cache").resolve()
    for f in (fresh_home / "cache" / "imported").rglob("*.npz"):
        assert f.resolve().is_relative_to(cache)


def _all(lib, m: Modality) -> list:
    return lib.get_many(lib.refs(m, collection="fuzz"))


def test_library_import_cli_names_each_rejected_file(
    fresh_home: Path, corpus: list[FuzzCase]
) -> None:
    folder = next(c.path.parent for c in corpus if c.modality is Modality.KINETIC)
    env = {**os.environ, "KURI_CUSTOMIZER_HOME": str(fresh_home)}
    cmd = [sys.executable, "-m", "kuri_customizer", "library", "import", str(folder)]
    cmd += ["-m", "kinetic", "-c", "fuzzcli", "--timeout", "10", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert "Traceback" not in proc.stderr
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    skipped = {s["file"]: s["reason"] for s in report["skipped"]}
    mine = [c for c in corpus if c.modality is Modality.KINETIC]
    for c in mine:
        if c.expect == "reject":
            assert c.path.name in skipped, c.path.name
            assert skipped[c.path.name].strip() and "\n" not in skipped[c.path.name]
        if c.expect == "ok":
            assert c.path.name not in skipped, (c.path.name, skipped.get(c.path.name))
    assert len(report["imported"]) + len(skipped) == len(mine)


def test_decoder_timeout_stops_a_hanging_file_and_recovers(tmp_path: Path) -> None:
    from kuri_customizer.library.decode import DecodeError, Decoder

    fifo = tmp_path / "never-written.wav"
    os.mkfifo(fifo)  # opening it for reading blocks forever: a decoder "hang"
    good = tmp_path / "good.wav"
    good.write_bytes(valid_bytes("wav", np.random.default_rng(0), tmp_path))
    with Decoder(timeout_s=2.0) as dec:
        with pytest.raises(DecodeError, match="took longer than 2 s"):
            dec.decode(fifo, Modality.AUDITORY, tmp_path / "x.npz")
        out = dec.decode(good, Modality.AUDITORY, tmp_path / "y.npz")  # a fresh worker
        assert Path(out.cache_file).is_file() and out.duration_s == pytest.approx(0.25)


def test_generator_rejects_bad_arguments(tmp_path: Path) -> None:
    from kuri_customizer.errors import KuriError
    from tests.harness.fuzz_media import modality_of

    with pytest.raises(KuriError, match="n: expected a count"):
        generate_cases(tmp_path, -1, seed=0)
    with pytest.raises(KuriError, match="kind: unknown 'exe'"):
        modality_of("exe")
    assert generate_cases(tmp_path, 0, seed=0) == []
    assert {modality_of(k) for k in KINDS} == set(Modality)


def test_decoder_crash_costs_only_that_file(tmp_path: Path) -> None:
    """A decoder dying mid-file (as a native segfault would) is reported; the next file works."""
    import signal
    import threading

    from kuri_customizer.library.decode import DecodeError, Decoder

    fifo = tmp_path / "blocks.wav"
    os.mkfifo(fifo)
    good = tmp_path / "good.wav"
    good.write_bytes(valid_bytes("wav", np.random.default_rng(1), tmp_path))
    with Decoder(timeout_s=30.0) as dec:
        dec.decode(good, Modality.AUDITORY, tmp_path / "warm.npz")  # the worker is up
        pid = dec._proc.pid  # noqa: SLF001 - the test plays the crashing native decoder
        timer = threading.Timer(0.5, os.kill, (pid, signal.SIGKILL))
        timer.start()
        try:
            with pytest.raises(DecodeError, match="decoder crashed"):
                dec.decode(fifo, Modality.AUDITORY, tmp_path / "x.npz")
        finally:
            timer.cancel()
        out = dec.decode(good, Modality.AUDITORY, tmp_path / "y.npz")
        assert Path(out.cache_file).is_file()
