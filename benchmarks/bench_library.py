"""Benchmark of the behavior library: build, open, search and thumbnails.

    .venv/bin/python benchmarks/bench_library.py            # full: cold build of everything
    .venv/bin/python benchmarks/bench_library.py --quick    # kinetic-only cold build, fewer runs

Prints one table: cold build time, warm open (in process and as a CLI process), search latency
(median and p95) over the builtin library and over a copy scaled to 100,000 behaviors, and
thumbnail time per modality. Everything runs in a temporary data directory.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

QUERIES = [
    "", "look", "look left", "searching", "blink", "sleepy", "nod bouncy", "sear", "happy",
    "alert", "light", "search magnifier", "box item", "info", "beep", "chirp up", "wait idle",
    "heart", "spin", "shake no", "double blink", "clock", "music", "zzzz nothing",
]  # fmt: skip
TAGS = [(), ("blink",), ("look", "left"), ("nod",)]


def pct(xs: list[float], q: float) -> float:
    """The q-quantile of xs (nearest rank)."""
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def search_times(lib, *, repeats: int) -> tuple[list[float], list[float]]:
    """(wall, CPU) seconds per search over QUERIES x modalities x tag filters.

    CPU time is reported too because wall time on a shared machine includes waiting for a core.
    """
    from kuri_customizer.names import MODALITIES

    out, cpu = [], []
    for _ in range(repeats):
        for q in QUERIES:
            for m in (None, *MODALITIES):
                for tags in TAGS if m is not None and m.value == "kinetic" else [()]:
                    t0, c0 = time.perf_counter(), time.process_time()
                    lib.search(q, modality=m, tags=tags, limit=100)
                    cpu.append(time.process_time() - c0)
                    out.append(time.perf_counter() - t0)
    return out, cpu


def scale_copy(src_home: Path, dst_home: Path, target: int) -> int:
    """Copy the database and add renamed copies of every behavior until ``target`` rows."""
    from kuri_customizer import paths
    from kuri_customizer.library import Library
    from kuri_customizer.library.db import collection_key

    Library(src_home).close()  # bring an older catalog layout up to date first

    dst_home.mkdir(parents=True, exist_ok=True)
    s = sqlite3.connect(str(paths.database_path(src_home)))
    d = sqlite3.connect(str(paths.database_path(dst_home)))
    s.backup(d)
    s.close()
    n = d.execute("SELECT COUNT(*) FROM lib_behaviors").fetchone()[0]
    base = n
    k = 0
    d.execute("BEGIN")
    while n < target:
        k += 1
        take = min(base, target - n)
        d.execute(
            "INSERT INTO lib_behaviors (collection, coll_order, modality, id, name, tags, description,"
            " source, recipe, duration_s, keys) SELECT ?, 1, modality, id, name || ' copy ' || ?,"
            " tags, description, source, recipe, duration_s, replace(keys, ?, ?)"
            " FROM lib_behaviors WHERE collection='builtin' ORDER BY rowid LIMIT ?",
            (f"scaled{k}", k, collection_key("builtin"), collection_key(f"scaled{k}"), take),
        )
        d.execute(
            "INSERT INTO lib_tags (tag, bid, modality) SELECT t.tag, c.rowid, t.modality"
            " FROM lib_tags t JOIN lib_behaviors b ON b.rowid = t.bid AND b.collection='builtin'"
            " JOIN lib_behaviors c ON c.collection = ? AND c.modality = b.modality AND c.id = b.id",
            (f"scaled{k}",),
        )
        n += take
    d.execute("COMMIT")
    d.execute("INSERT INTO lib_fts(lib_fts) VALUES ('optimize')")
    d.execute("ANALYZE")
    d.close()
    return n


def thumb_times(lib, modality, n: int) -> list[float]:
    """Seconds per thumbnail (data generation + drawing + PNG) for n behaviors."""
    from kuri_customizer.library import thumbnails

    src = lib.source(modality)
    refs = lib.refs(modality)[:: max(1, lib.count(modality) // n)][:n]
    out = []
    for r in refs:
        b = lib.get(r)
        t0 = time.perf_counter()
        data = thumbnails.data_for_thumbnail(src, b.recipe)
        thumbnails.render_png(modality, data)
        out.append(time.perf_counter() - t0)
    return out


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its finished children."""
    import resource

    me, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="kinetic-only cold build, fewer repeats")
    ap.add_argument("--size", type=int, default=100_000, help="rows of the scaled copy")
    args = ap.parse_args()

    from kuri_customizer.library import Library, open_library
    from kuri_customizer.library.build import available_sources, build_builtin

    rows: list[tuple[str, str, str]] = []
    tmp = Path(tempfile.mkdtemp(prefix="bench-library-"))
    try:
        home = tmp / "home"
        c0 = cpu_seconds()
        t0 = time.perf_counter()
        if args.quick:
            lib = Library(home)
            srcs = [s for s in available_sources(lib) if s.modality.value == "kinetic"]
            build_builtin(lib, progress=False, sources=srcs)
            label = "cold build, kinetic only (s)"
        else:
            lib = open_library(home, progress=True)
            label = "cold build, records + thumbnails (s)"
        cold = time.perf_counter() - t0
        cold_cpu = cpu_seconds() - c0
        rows.append((label, f"{cold:.1f}", f"{lib.count()} behaviors, wall"))
        rows.append(
            (label.replace("(s)", "CPU (s)"), f"{cold_cpu:.1f}",
             f"all processes; / 2 cores = {cold_cpu / 2:.1f} s on an idle machine")
        )  # fmt: skip
        if args.quick:  # the rest of the records (no thumbnails) so search sees the whole library
            build_builtin(lib, progress=False, thumbs=False)

        warm = []
        for _ in range(5):
            t0 = time.perf_counter()
            open_library(home, progress=False).close()
            warm.append(time.perf_counter() - t0)
        rows.append(("warm open, in process (s)", f"{statistics.median(warm):.3f}", "median of 5"))
        env = dict(os.environ, KURI_CUSTOMIZER_HOME=str(home))
        exe = [sys.executable, "-m", "kuri_customizer", "library", "stats", "--json"]
        cli = []
        for _ in range(3 if not args.quick else 1):
            t0 = time.perf_counter()
            subprocess.run(exe, env=env, check=True, capture_output=True, cwd=REPO)
            cli.append(time.perf_counter() - t0)
        rows.append(
            (
                "warm `library stats` process (s)",
                f"{statistics.median(cli):.3f}",
                "incl. interpreter",
            )
        )

        reps = 1 if args.quick else 3
        small, small_cpu = search_times(lib, repeats=reps)
        rows.append(
            (f"search @ {lib.count()} p50 / p95 wall (ms)",
             f"{1e3 * statistics.median(small):.2f} / {1e3 * pct(small, 0.95):.2f}", f"{len(small)} queries")
        )  # fmt: skip
        rows.append(
            (f"search @ {lib.count()} p50 / p95 CPU (ms)",
             f"{1e3 * statistics.median(small_cpu):.2f} / {1e3 * pct(small_cpu, 0.95):.2f}", "process time")
        )  # fmt: skip
        big_home = tmp / "scaled"
        n = scale_copy(home, big_home, args.size)
        big = Library(big_home)
        big_t, big_cpu = search_times(big, repeats=reps)
        p95 = pct(big_t, 0.95)
        rows.append(
            (f"search @ {n} p50 / p95 wall (ms)",
             f"{1e3 * statistics.median(big_t):.2f} / {1e3 * p95:.2f}",
             f"{len(big_t)} queries; p95 ratio to {lib.count()}: {p95 / pct(small, 0.95):.2f}x")
        )  # fmt: skip
        rows.append(
            (f"search @ {n} p50 / p95 CPU (ms)",
             f"{1e3 * statistics.median(big_cpu):.2f} / {1e3 * pct(big_cpu, 0.95):.2f}",
             f"p95 ratio to {lib.count()}: {pct(big_cpu, 0.95) / pct(small_cpu, 0.95):.2f}x")
        )  # fmt: skip
        for src in available_sources(lib):
            ts = thumb_times(lib, src.modality, 20 if args.quick else 60)
            rows.append(
                (f"thumbnail {src.modality.value} (ms)", f"{1e3 * statistics.median(ts):.1f}",
                 f"median of {len(ts)}; data + draw + PNG, 1 process")
            )  # fmt: skip
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    width = max(len(r[0]) for r in rows)
    print(f"{'measure':{width}s}  {'value':>16s}  notes")
    for name, value, note in rows:
        print(f"{name:{width}s}  {value:>16s}  {note}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        json.dumps(
            {"cpu_count": os.cpu_count(), "load_avg_1min": round(load, 2), "quick": args.quick}
        )
    )


if __name__ == "__main__":
    main()
