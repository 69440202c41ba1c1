"""Pages in waves: many headless pages connect to one AppServer, try behaviors and leave
(issue 15). Used by ``benchmarks/bench_pages.py`` and the slow test of page clean-up.

    rows = run_waves(data_dir, pages=100, wave=10)   # one dict per wave: rss, threads, ...
"""

from __future__ import annotations

import collections
import contextlib
import os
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


POOL_LIMIT = 32
"""The most workers an executor of the app's process keeps: viser runs GUI and scene callbacks
on its server's ``ThreadPoolExecutor(max_workers=32)`` (``viser/_viser.py``), and asyncio's
default executor holds at most ``min(32, cpus + 4)``. A pool starts one more worker whenever a
task arrives while every worker is busy, so how many it reaches depends on the machine's load
(8 of viser's seen at load 5-9 on 2 cores), never on how many pages came and went."""


def thread_counts() -> tuple[int, int, int]:
    """(threads other than executor workers, the most workers of any one executor, executors).

    Executor workers are bounded (:data:`POOL_LIMIT`) and reused, so they are counted apart:
    a page that leaves a thread behind shows in the first number, a page that leaves an
    executor behind in the third."""
    pools: collections.Counter[str] = collections.Counter()
    other = 0
    for t in threading.enumerate():
        if t.name.startswith("ThreadPoolExecutor-"):
            pools[t.name.rpartition("_")[0]] += 1
        else:
            other += 1
    return other, max(pools.values(), default=0), len(pools)


_CONNECT = threading.Lock()


def connect(app: Any) -> tuple[Any, Any]:
    """A new headless page and the server's Page for it (one connection at a time, so each
    client is paired with its own page)."""
    from tests.harness.headless import HeadlessClient

    with _CONNECT:
        before = set(app.pages)
        client = HeadlessClient(f"ws://127.0.0.1:{app.port}")
        wait(lambda: set(app.pages) - before)
        (cid,) = list(set(app.pages) - before)[:1]
        return client, app.pages[cid]


def visit(app: Any, user: str, tries: int = 3) -> None:
    """One page: connect, open ``user``, try ``tries`` behaviors, leave."""
    client, page = connect(app)
    try:
        wait(lambda: page.built)
        wait(lambda: page.session.player is not None)
        page.open_user(user)
        refs = [b.ref for b in page.session.search(page.session.modality).behaviors[:tries]]
        for ref in refs:
            page.session.try_option(ref)
            time.sleep(0.05)
    finally:
        client.close()


ERRORS: list[str] = []
"""Failures of visits (a visit runs on its own thread, so they are collected here)."""


def _visit(app: Any, user: str) -> None:
    try:
        visit(app, user)
    except Exception as exc:  # noqa: BLE001 - counted and reported in the rows
        ERRORS.append(f"{user}: {type(exc).__name__}: {exc}")


def run_waves(
    home: Path, pages: int, wave: int, *, learning: bool = True
) -> list[dict[str, float]]:
    """``pages`` visits in waves of ``wave`` (after a warm-up wave); one row per wave: ``rss``
    (MiB), ``threads``, ``pool`` and ``pools`` (:func:`thread_counts`), ``wall`` and ``cpu`` (s),
    ``errors`` (failed visits so far); the first row (wave 0) also has ``start`` (threads
    before any page) and the last ``last_page_ok``."""
    from kuri_customizer.app.server import AppServer, release_memory
    from kuri_customizer.app.services import Services

    ERRORS.clear()
    app = AppServer(home, port=0, services=Services(home, learning=learning)).start()
    rows = []
    try:
        app.wait_library(600)
        threads_start = threading.active_count()
        # A warm-up wave of the same size: imports, first-use caches and the lazily grown
        # worker pools (viser's, asyncio's) are not a leak.
        warm = [threading.Thread(target=_visit, args=(app, f"warm{i}")) for i in range(wave)]
        for w in warm:
            w.start()
        for w in warm:
            w.join()
        wait(lambda: not app.pages)
        release_memory()
        threads0, pool0, pools0 = thread_counts()
        rows.append(
            {
                "wave": 0,
                "pages": 0,
                "rss": rss_mib(),
                "threads": threads0,
                "pool": pool0,
                "pools": pools0,
                "start": threads_start,
            }
        )
        done = 0
        n = 0
        while done < pages:
            n += 1
            k = min(wave, pages - done)
            t0, c0 = time.perf_counter(), time.process_time()
            workers = [
                threading.Thread(target=_visit, args=(app, f"u{done + i}")) for i in range(k)
            ]
            for w in workers:
                w.start()
            for w in workers:
                w.join()
            wait(lambda: not app.pages)
            with contextlib.suppress(TimeoutError):  # a leak shows in the table
                wait(lambda: thread_counts()[0] <= threads0, timeout=10.0)
            release_memory()
            done += k
            threads, pool, pools = thread_counts()
            rows.append(
                {
                    "wave": n,
                    "pages": done,
                    "rss": rss_mib(),
                    "threads": threads,
                    "pool": pool,
                    "pools": pools,
                    "wall": time.perf_counter() - t0,
                    "cpu": time.process_time() - c0,
                    "errors": float(len(ERRORS)),
                }
            )
            if os.environ.get("KURI_BENCH_THREADS"):
                names = collections.Counter(
                    "".join(c for c in t.name if not c.isdigit()) for t in threading.enumerate()
                )
                print(f"wave {n} threads: {dict(names)}", flush=True)
        visit(app, "last")  # a normal page still works
        rows[-1]["last_page_ok"] = 1.0
    finally:
        app.stop()
    return rows
