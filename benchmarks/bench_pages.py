"""Benchmark: the server under many pages (issue 15) — memory and threads after pages leave.

    .venv/bin/python benchmarks/bench_pages.py --data-dir DIR            # 100 pages, waves of 10
    .venv/bin/python benchmarks/bench_pages.py --data-dir DIR --pages 30 --wave 5

Pages connect to one AppServer on 127.0.0.1 in bounded waves (headless websocket clients,
:mod:`kuri_customizer.app.headless`); each opens a profile, searches and tries three
behaviors (robot, player and scene at work), then leaves. After each wave, when the server
has dropped the wave's pages, the table prints RSS (MiB), live threads and the wave's wall
and CPU time. The check of the issue: RSS after the last wave within 100 MiB of RSS after wave
2, and the thread count back to its value before the first page. A last page then checks the
server still works. The library must be built in DIR (it is cloned to a temp dir).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


def rss_mib() -> float:
    """Resident set size of this process, MiB (from /proc)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def wait(cond: Any, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError("condition not met")
        time.sleep(0.01)


def visit(app: Any, user: str, tries: int = 3) -> None:
    """One page: connect, open ``user``, try ``tries`` behaviors, leave."""
    from kuri_customizer.app.headless import HeadlessClient

    before = set(app.pages)
    client = HeadlessClient(f"ws://127.0.0.1:{app.port}")
    try:
        wait(lambda: set(app.pages) - before)
        (cid,) = list(set(app.pages) - before)[:1]
        page = app.pages[cid]
        wait(lambda: page.built)
        wait(lambda: page.session.player is not None)
        page.open_user(user)
        refs = [b.ref for b in page.session.search(page.session.modality).behaviors[:tries]]
        for ref in refs:
            page.session.try_option(ref)
            time.sleep(0.05)
    finally:
        client.close()


def run(home: Path, pages: int, wave: int) -> list[dict[str, float]]:
    from kuri_customizer.app.server import AppServer, release_memory
    from kuri_customizer.app.services import Services

    app = AppServer(home, port=0, services=Services(home, learning=False)).start()
    rows = []
    try:
        app.wait_library(600)
        visit(app, "warmup")  # imports and first-use caches are not a leak
        wait(lambda: not app.pages)
        release_memory()
        threads0 = threading.active_count()
        rows.append({"wave": 0, "pages": 0, "rss": rss_mib(), "threads": threads0})
        done = 0
        n = 0
        while done < pages:
            n += 1
            k = min(wave, pages - done)
            t0, c0 = time.perf_counter(), time.process_time()
            workers = [threading.Thread(target=visit, args=(app, f"u{done + i}")) for i in range(k)]
            for w in workers:
                w.start()
            for w in workers:
                w.join()
            wait(lambda: not app.pages)
            wait(lambda: threading.active_count() <= threads0, timeout=20.0)
            release_memory()
            done += k
            rows.append(
                {
                    "wave": n,
                    "pages": done,
                    "rss": rss_mib(),
                    "threads": threading.active_count(),
                    "wall": time.perf_counter() - t0,
                    "cpu": time.process_time() - c0,
                }
            )
        visit(app, "last")  # a normal page still works
        rows[-1]["last_page_ok"] = 1.0
    finally:
        app.stop()
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=os.environ.get("KURI_CUSTOMIZER_HOME"))
    parser.add_argument("--pages", type=int, default=100)
    parser.add_argument("--wave", type=int, default=10)
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.data_dir is None:
        parser.error("--data-dir DIR (a data directory with the library built) is required")
    from kuri_customizer.library import clone_data_dir

    home = clone_data_dir(Path(args.data_dir), Path(tempfile.mkdtemp(prefix="kuri-bench-pages-")))
    try:
        rows = run(home, args.pages, args.wave)
    finally:
        shutil.rmtree(home, ignore_errors=True)
    print(f"load: {Path('/proc/loadavg').read_text().strip()}")
    print(f"{'wave':>4} {'pages':>5} {'RSS MiB':>8} {'threads':>7} {'wall s':>7} {'CPU s':>6}")
    for r in rows:
        wall = f"{r['wall']:7.1f}" if "wall" in r else f"{'-':>7}"
        cpu = f"{r['cpu']:6.1f}" if "cpu" in r else f"{'-':>6}"
        print(f"{r['wave']:>4} {r['pages']:>5} {r['rss']:8.0f} {r['threads']:>7} {wall} {cpu}")
    base = rows[min(2, len(rows) - 1)]["rss"]
    growth = rows[-1]["rss"] - base
    threads_back = rows[-1]["threads"] <= rows[0]["threads"]
    print(f"RSS after the last wave - after wave 2: {growth:+.0f} MiB (limit +100)")
    print(f"threads back to {rows[0]['threads']}: {threads_back}; last page ok: "
          f"{bool(rows[-1].get('last_page_ok'))}")  # fmt: skip
    return 0 if growth <= 100 and threads_back else 1


if __name__ == "__main__":
    sys.exit(main())
