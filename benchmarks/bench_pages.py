"""Benchmark: the server under many pages (issue 15) — memory and threads after pages leave.

    .venv/bin/python benchmarks/bench_pages.py --data-dir DIR            # 100 pages, waves of 10
    .venv/bin/python benchmarks/bench_pages.py --data-dir DIR --pages 30 --wave 5

Pages connect to one AppServer on 127.0.0.1 in bounded waves (headless websocket clients,
:mod:`tests.harness.headless`); each opens a profile, searches and tries three
behaviors (robot, player and scene at work), then leaves. After each wave, when the server
has dropped the wave's pages, the table prints RSS (MiB), live threads (executor workers, which
are bounded and reused, apart: ``pool``) and the wave's wall and CPU time. The check of the issue: RSS after the last wave within 100 MiB of RSS after wave
2, and the thread count back to its value before the first page. A last page then checks the
server still works. The library must be built in DIR (it is cloned to a temp dir).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # tests.harness


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=os.environ.get("KURI_CUSTOMIZER_HOME"))
    parser.add_argument("--pages", type=int, default=100)
    parser.add_argument("--wave", type=int, default=10)
    parser.add_argument(
        "--no-learning", action="store_true", help="Services(learning=False): no suggestions"
    )
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.data_dir is None:
        parser.error("--data-dir DIR (a data directory with the library built) is required")
    from kuri_customizer.library import clone_data_dir
    from tests.harness.pagewaves import POOL_LIMIT, run_waves

    home = clone_data_dir(Path(args.data_dir), Path(tempfile.mkdtemp(prefix="kuri-bench-pages-")))
    try:
        rows = run_waves(home, args.pages, args.wave, learning=not args.no_learning)
    finally:
        shutil.rmtree(home, ignore_errors=True)
    print(f"load: {Path('/proc/loadavg').read_text().strip()}")
    print(f"{'wave':>4} {'pages':>5} {'RSS MiB':>8} {'threads':>7} {'pool':>4} {'wall s':>7} "
          f"{'CPU s':>6}")  # fmt: skip
    for r in rows:
        wall = f"{r['wall']:7.1f}" if "wall" in r else f"{'-':>7}"
        cpu = f"{r['cpu']:6.1f}" if "cpu" in r else f"{'-':>6}"
        print(
            f"{r['wave']:>4} {r['pages']:>5} {r['rss']:8.0f} {r['threads']:>7} {r['pool']:>4} "
            f"{wall} {cpu}"
        )
    base = rows[min(2, len(rows) - 1)]["rss"]
    growth = rows[-1]["rss"] - base
    threads_back = rows[-1]["threads"] <= rows[0]["threads"] and all(
        r["pool"] <= POOL_LIMIT for r in rows
    )
    print(f"RSS after the last wave - after wave 2: {growth:+.0f} MiB (limit +100)")
    print(f"threads: {rows[0]['start']} at server start, {rows[0]['threads']} after the warm-up "
          f"wave")  # fmt: skip
    print(f"threads back to {rows[0]['threads']} (executor workers counted apart, at most "
          f"{POOL_LIMIT} a pool): {threads_back}; last page ok: "
          f"{bool(rows[-1].get('last_page_ok'))}")  # fmt: skip
    errors = int(rows[-1].get("errors", 0))
    print(f"failed visits: {errors}")
    return 0 if growth <= 100 and threads_back and errors == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
