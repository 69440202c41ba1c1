"""Crash safety and write latency of the store.

    .venv/bin/python benchmarks/bench_reliability.py          # 100 SIGKILLs, 10,000 fuzzed bundles
    .venv/bin/python benchmarks/bench_reliability.py --quick  # 20 SIGKILLs, 1,000 fuzzed bundles

Table 1: a scripted session through the Store API killed with SIGKILL at seeded random moments
(tests.harness.crashtest): kills, events acknowledged, events lost (must be 0),
integrity failures (must be 0). Table 2: seeded bundle fuzzing (tests.harness.bundle_fuzz):
cases, rejected, unexpected exceptions and multi-line messages (both must be 0). Table 3:
median / p95 latency of each Store write (one committed, fsynced transaction; 200 calls per
method, 50 with --quick) and its ratio to the median of ``log_search``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # tests.harness

from kuri_customizer.store import Store  # noqa: E402
from tests.harness.bundle_fuzz import fuzz_bundle, make_sample_bundle  # noqa: E402
from tests.harness.crashtest import run_kill_harness  # noqa: E402


def latency_table(root: Path, n: int, seed: int) -> list[tuple[str, float, float]]:
    """(method, median ms, p95 ms) of each write method over ``n`` calls."""
    rng = np.random.default_rng(seed)
    store = Store.open(root)
    times: dict[str, list[float]] = {}

    def timed(name: str, fn, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        times.setdefault(name, []).append((time.perf_counter() - t0) * 1000)
        return out

    for i in range(n):
        refs = [f"kinetic:{int(x)}" for x in rng.choice(2125, 100, replace=False)]
        timed("log_search", store.log_search, "u", "idle", "kinetic", f"q{i}", ["calm"])
        pid = timed(
            "log_presented (100)",
            store.log_presented,
            "u",
            "idle",
            "kinetic",
            refs,
            context="search",
        )
        timed("log_try", store.log_try, "u", pid, refs[i % 100])
        timed("log_query_answer", store.log_query_answer, "u", "idle", "kinetic", refs[:3], refs[1])
        timed("log_ranking (5)", store.log_ranking, "u", "idle", "kinetic", refs[:5], trial=i)
        timed("finalize", store.finalize, "u", "idle", "kinetic", refs[0])
        timed("set_ui_state", store.set_ui_state, "u", {"i": i, "refs": refs[:10]})
    store.close()
    return [(k, float(np.median(v)), float(np.percentile(v, 95))) for k, v in times.items()]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 kills, 1,000 fuzz cases")
    parser.add_argument("--fuzz", type=int, default=None, help="fuzzed bundles (10,000)")
    parser.add_argument("--kills", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    kills = args.kills or (20 if args.quick else 100)
    writes = 50 if args.quick else 200
    cases = args.fuzz or (1000 if args.quick else 10_000)
    with tempfile.TemporaryDirectory() as tmp:
        report = run_kill_harness(Path(tmp) / "kill", kills=kills, seed=args.seed)
        fuzz = fuzz_bundle(make_sample_bundle(Path(tmp) / "bundle"), cases=cases, seed=args.seed)
        rows = latency_table(Path(tmp) / "lat", writes, args.seed)
    print(f"## SIGKILL harness (seed {args.seed})")
    print("| kills | acknowledged | lost | integrity failures | events in db | s per kill |")
    print("|---:|---:|---:|---:|---:|---:|")
    print(
        f"| {report.kills} | {report.acknowledged} | {report.lost} | {report.integrity_failures}"
        f" | {report.events_in_db} | {report.seconds / max(1, report.kills):.2f} |"
    )
    for p in report.problems:
        print(f"problem: {p}")
    print(f"\n## Bundle fuzzing (seed {args.seed})")
    print("| cases | rejected | unexpected exceptions | multi-line messages | ms per case |")
    print("|---:|---:|---:|---:|---:|")
    print(
        f"| {fuzz.cases} | {fuzz.rejected} | {fuzz.unexpected} | {fuzz.multiline}"
        f" | {1000 * fuzz.seconds / max(1, fuzz.cases):.1f} |"
    )
    for p in fuzz.examples:
        print(f"unexpected: {p}")
    base = next(m for name, m, _ in rows if name == "log_search")
    print(f"\n## Store write latency ({writes} calls each; WAL, synchronous=FULL)")
    print("| method | median ms | p95 ms | ratio to log_search |")
    print("|---|---:|---:|---:|")
    for name, med, p95 in rows:
        print(f"| {name} | {med:.2f} | {p95:.2f} | {med / base:.2f} |")
    ok = report.lost == 0 and report.integrity_failures == 0 and report.kills == kills
    ok = ok and fuzz.unexpected == 0 and fuzz.multiline == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
