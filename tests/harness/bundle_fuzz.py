"""Seeded fuzzing of bundles: ``validate_bundle`` must report, never crash.

    report = fuzz_bundle(Path("good-bundle"), cases=10_000, seed=0)
    assert report.unexpected == 0 and report.multiline == 0

Each case mutates a copy of a valid bundle — signals.json (a value replaced by another type, a
key dropped or added, the text truncated or bytes flipped) and/or one asset (truncated, bytes
flipped, emptied, replaced by another asset, deleted) — runs ``validate_bundle`` and restores
the files. ``unexpected`` counts problems that came from the catch-all guard (an exception the
validator did not anticipate): it must stay 0.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.export.validate import validate_bundle

_VALUES: tuple[Any, ...] = (
    None,
    True,
    0,
    -1,
    2**63,
    1e308,
    -0.0,
    "",
    "x" * 300,
    "../../etc/passwd",
    "/abs/path.csv",
    "kinetic:1",
    "visual:-3",
    [],
    [1, 2, 3],
    {},
    {"ref": "auditory:1"},
    "2026-01-01T00:00:00Z",
)


@dataclass
class FuzzReport:
    """What fuzzing found."""

    cases: int = 0
    """Mutated bundles validated."""
    rejected: int = 0
    """Cases with at least one error (the rest only had warnings or nothing)."""
    unexpected: int = 0
    """Problems produced by the validator's catch-all guard: must be 0."""
    multiline: int = 0
    """Problems whose text spans lines: must be 0."""
    seconds: float = 0.0
    """Wall time."""
    examples: list[str] = field(default_factory=list)
    """A few unexpected problems, for the report."""


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _paths(v, (*prefix, i))
    return out


def _mutate_doc(doc: Any, rng: np.random.Generator) -> Any:
    doc = json.loads(json.dumps(doc))
    paths = [p for p in _paths(doc) if p]
    path = paths[int(rng.integers(len(paths)))]
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    op = int(rng.integers(3))
    if op == 0:
        parent[path[-1]] = _VALUES[int(rng.integers(len(_VALUES)))]
    elif op == 1 and isinstance(parent, dict):
        del parent[path[-1]]
    elif isinstance(parent, dict):
        parent[f"extra{int(rng.integers(10))}"] = _VALUES[int(rng.integers(len(_VALUES)))]
    else:
        parent.append(_VALUES[int(rng.integers(len(_VALUES)))])
    return doc


def _mutate_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    op = int(rng.integers(4))
    if op == 0 or not data:
        return data[: int(rng.integers(len(data) + 1))]
    if op == 1:
        buf = bytearray(data)
        for _ in range(int(rng.integers(1, 16))):
            buf[int(rng.integers(len(buf)))] = int(rng.integers(256))
        return bytes(buf)
    if op == 2:
        return b""
    return bytes(rng.integers(0, 256, int(rng.integers(1, 512)), dtype=np.uint8))


def fuzz_bundle(bundle: Path, *, cases: int, seed: int, workdir: Path | None = None) -> FuzzReport:
    """Validate ``cases`` seeded mutations of the (valid, folder) ``bundle``.

    The bundle is copied into ``workdir`` (default: beside it) and never modified itself.
    """
    rng = np.random.default_rng(seed)
    work = Path(workdir) if workdir is not None else bundle.parent / f".fuzz-{bundle.name}"
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(bundle, work)
    originals = {
        str(p.relative_to(work)): p.read_bytes() for p in sorted(work.rglob("*")) if p.is_file()
    }
    doc = json.loads(originals["signals.json"])
    assets = [n for n in originals if n != "signals.json"]
    report = FuzzReport()
    start = time.perf_counter()
    try:
        for _ in range(cases):
            touched: list[str] = []
            what = int(rng.integers(4))
            if what in (0, 2):
                text = json.dumps(_mutate_doc(doc, rng)).encode()
                if rng.random() < 0.2:
                    text = _mutate_bytes(text, rng)
                (work / "signals.json").write_bytes(text)
                touched.append("signals.json")
            if what in (1, 2) and assets:
                name = assets[int(rng.integers(len(assets)))]
                target = work / name
                if rng.random() < 0.15:
                    target.unlink()
                elif rng.random() < 0.15:
                    other = assets[int(rng.integers(len(assets)))]
                    target.write_bytes(originals[other])
                else:
                    target.write_bytes(_mutate_bytes(originals[name], rng))
                touched.append(name)
            if what == 3:
                (work / "signals.json").write_bytes(_mutate_bytes(originals["signals.json"], rng))
                touched.append("signals.json")
            problems = validate_bundle(work)
            report.cases += 1
            report.rejected += any(p.is_error for p in problems)
            for p in problems:
                if "\n" in str(p):
                    report.multiline += 1
                if p.message.startswith("could not be checked ("):
                    report.unexpected += 1
                    if len(report.examples) < 5:
                        report.examples.append(str(p))
            for name in touched:
                (work / name).write_bytes(originals[name])
    finally:
        shutil.rmtree(work, ignore_errors=True)
        report.seconds = time.perf_counter() - start
    return report


class _SampleLibrary:
    """Three small synthetic behaviors (one per modality), for a self-contained sample bundle."""

    version = "sample"

    def get(self, ref: Any) -> Any:
        from kuri_customizer.library.records import Behavior
        from kuri_customizer.names import BehaviorRef

        r = BehaviorRef.parse(ref)
        return Behavior(r, f"sample {r}", ("sample",), "synthetic sample", "builtin")

    def load(self, ref: Any) -> Any:
        from kuri_customizer.library.records import AuditoryData, KineticData, VisualData
        from kuri_customizer.names import BehaviorRef, Modality

        r = BehaviorRef.parse(ref)
        rng = np.random.default_rng(r.id)
        if r.modality is Modality.VISUAL:
            return VisualData(rng.integers(0, 256, (3, 12, 12, 3), dtype=np.uint8), fps=6.0)
        if r.modality is Modality.AUDITORY:
            t = np.arange(1600) / 8000
            return AuditoryData((0.4 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), 8000)
        t = np.linspace(0.0, 5.0, 50)
        q = np.stack([0.5 * np.sin(t * 3), -0.3 * np.sin(t * np.pi / 5), 0.1 + 0.0 * t], axis=1)
        return KineticData(q, rate=9.8)


def make_sample_bundle(out: Path) -> Path:
    """Write a small valid bundle (every modality of ``idle``; ``searching`` kinetic only)."""
    from kuri_customizer.export.bundle import build_bundle_files, write_bundle_files
    from kuri_customizer.names import BehaviorRef, Modality, Signal

    choices = {
        Signal.IDLE: {m: BehaviorRef.builtin(m, 1) for m in Modality},
        Signal.SEARCHING: {Modality.KINETIC: BehaviorRef.builtin("kinetic", 2)},
    }
    files = build_bundle_files("sample", choices, _SampleLibrary(), webm=False)
    return write_bundle_files(files, out)
