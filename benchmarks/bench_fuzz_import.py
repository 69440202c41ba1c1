"""Fuzzing the media importers with ≥ 1,000 hostile files (issue 9, bad input).

    .venv/bin/python benchmarks/bench_fuzz_import.py                  # 1,100 files, seed 0
    .venv/bin/python benchmarks/bench_fuzz_import.py --quick          # 165 files
    .venv/bin/python benchmarks/bench_fuzz_import.py --home DIR       # reuse a built library

Generates a seeded corpus (:mod:`tests.harness.fuzz_media`) of corrupted, truncated,
mislabelled and hostile-named GIF/MP4/WebM/PNG/JPG/WAV/MP3/OGG/FLAC/CSV/NPY files, imports it
with the real importer (decoding in a child process with a per-file timeout) into a temporary
data directory holding the built-in library, and prints one table: files per kind, imported,
rejected, decoder crashes (isolated), hangs (timeouts), unexpected outcomes, the most common
rejection reasons, and wall time. Exits 1 when the import raised, a file went unreported, an
expected-valid file was rejected, an invalid one was imported, or the built-in library changed.
"""

from __future__ import annotations

import argparse
import collections
import re
import sqlite3
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def _copy_db(src_home: Path, dst_home: Path) -> None:
    from kuri_customizer import paths

    src = sqlite3.connect(str(paths.database_path(src_home)))
    dst = sqlite3.connect(str(paths.database_path(dst_home)))
    try:
        src.backup(dst)
    finally:
        src.close()
        dst.close()


def _builtin_snapshot(lib) -> tuple[dict[str, int], list[tuple]]:
    from kuri_customizer.names import BehaviorRef, Modality

    counts = {m.value: lib.count(m, collection="builtin") for m in Modality}
    picks = [f"{m.value}:{i}" for m in Modality for i in (0, 1, 7) if counts[m.value] > i]
    recs = []
    for ref in picks:
        b = lib.get(BehaviorRef.parse(ref))
        recs.append((str(b.ref), b.name, tuple(b.tags), b.description))
    return counts, recs


def _reason_class(reason: str) -> str:
    """A reason with its numbers and quoted parts blanked, for counting."""
    r = re.sub(r"\(.*\)", "(...)", reason)
    r = re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "N", r)
    return r[:70]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="165 files instead of 1,100.")
    parser.add_argument("--n", type=int, default=None, help="Number of files.")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=10.0, help="Per-file timeout (s).")
    parser.add_argument("--home", type=Path, default=None, help="A built data dir to copy.")
    args = parser.parse_args()
    n = args.n or (165 if args.quick else 1100)

    from kuri_customizer.library import Library, open_library
    from tests.harness.fuzz_media import KINDS, generate_cases, import_cases

    with tempfile.TemporaryDirectory(prefix="kuri-fuzz-") as tmp:
        home = Path(tmp) / "home"
        home.mkdir()
        t0 = time.perf_counter()
        if args.home:
            _copy_db(args.home, home)
            lib = Library(home)
        else:
            lib = open_library(home, build=True, progress=False)
        t_build = time.perf_counter() - t0
        before = _builtin_snapshot(lib)
        t0 = time.perf_counter()
        cases = generate_cases(Path(tmp) / "corpus", n, seed=args.seed)
        t_gen = time.perf_counter() - t0
        t0 = time.perf_counter()
        raised = None
        try:
            outcomes, extra = import_cases(lib, cases, timeout_s=args.timeout)
        except Exception as exc:  # noqa: BLE001 - a fuzz run reports, never dies
            raised, outcomes, extra = f"{type(exc).__name__}: {exc}", [], []
        t_import = time.perf_counter() - t0
        after = _builtin_snapshot(lib)
        lib.close()

    print(f"fuzz import: {n} files, seed {args.seed}, per-file timeout {args.timeout:g} s")
    print(f"{'kind':6} {'files':>6} {'ok?':>5} {'imported':>9} {'rejected':>9} "
          f"{'crashes':>8} {'hangs':>6} {'unexpected':>11}")  # fmt: skip
    rows = []
    for kind in (*KINDS, "all"):
        mine = [o for o in outcomes if kind in ("all", o.case.kind)]
        rows.append(
            (
                kind,
                len(mine),
                sum(o.case.expect == "ok" for o in mine),
                sum(o.imported for o in mine),
                sum(not o.imported for o in mine),
                sum(o.crash for o in mine),
                sum(o.hang for o in mine),
                sum(not o.as_expected for o in mine),
            )
        )
    for r in rows:
        print(f"{r[0]:6} {r[1]:6d} {r[2]:5d} {r[3]:9d} {r[4]:9d} {r[5]:8d} {r[6]:6d} {r[7]:11d}")
    reasons = collections.Counter(_reason_class(o.reason) for o in outcomes if o.reason)
    print("\nrejection reasons (most common):")
    for reason, count in reasons.most_common(12):
        print(f"  {count:5d}  {reason}")
    unreported = [o for o in outcomes if o.reason and o.reason.startswith("(not ")]
    multiline = [o for o in outcomes if o.reason and "\n" in o.reason]
    unexpected = [o for o in outcomes if not o.as_expected]
    for o in unexpected[:10]:
        print(f"  UNEXPECTED {o.case.path.name!r} ({o.case.mutation}, expect {o.case.expect}): "
              f"imported={o.imported} reason={o.reason!r}")  # fmt: skip
    for rel, why in extra[:5]:
        print(f"  NOTE report entry naming no corpus file: {rel}: {why}")
    print(f"\nimporter raised: {raised or 'no'}; unreported files: {len(unreported)}; "
          f"multi-line reasons: {len(multiline)}; other report entries: {len(extra)}")  # fmt: skip
    print(f"builtin library unchanged: {before == after} (counts {after[0]})")
    print(f"wall time: generate {t_gen:.1f} s, import {t_import:.1f} s "
          f"({1000 * t_import / max(1, n):.0f} ms/file), library setup {t_build:.1f} s")  # fmt: skip
    failed = bool(raised or unreported or multiline or unexpected or before != after)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
