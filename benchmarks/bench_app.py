"""Benchmark: how fast the app shows the first 100 options (the issue asks ≤ 5 s after start).

    .venv/bin/python benchmarks/bench_app.py --data-dir DIR            # library built in DIR
    .venv/bin/python benchmarks/bench_app.py --data-dir DIR --quick    # fewer repeats
    .venv/bin/python benchmarks/bench_app.py --data-dir DIR --browser  # + headless Chromium

Rows:
- ``server: start → page ready``: AppServer.start with the library already built until a
  connected page (raw websocket client) has its panels;
- ``server: open user → 100 options``: a profile opens, the search runs, is logged, and the
  100 option buttons with thumbnails are sent;
- ``browser: start → 100 thumbnails`` (``--browser``): from AppServer.start until headless
  Chromium shows 100 thumbnails after the user opens a profile (``--user`` mode), page load
  and WebGL start-up included.

Each row: median, min and max over the repeats, and the median as a ratio of the 5 s budget.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # tests.harness

BUDGET_S = 5.0


def server_run(home: Path, user: str) -> tuple[float, float]:
    """(start → page ready, open user → 100 options) in seconds."""
    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services
    from kuri_customizer.names import Modality
    from tests.harness.headless import HeadlessClient

    t0 = time.perf_counter()
    app = AppServer(home, port=0, services=Services(home, learning=False)).start()
    try:
        app.wait_library(600)
        client = HeadlessClient(f"ws://127.0.0.1:{app.port}")
        while not app.pages or not next(iter(app.pages.values())).built:
            time.sleep(0.01)
        t_ready = time.perf_counter() - t0
        page = next(iter(app.pages.values()))
        t1 = time.perf_counter()
        page.open_user(user)
        assert len(page.explore.buttons) == 100, len(page.explore.buttons)
        assert page.session.modality == Modality.VISUAL
        assert app.server is not None
        app.server.flush()
        t_open = time.perf_counter() - t1
        client.close()
        return t_ready, t_open
    finally:
        app.stop()


def browser_run(home: Path, user: str) -> float:
    """Seconds from AppServer.start to 100 visible thumbnails in headless Chromium."""
    from playwright.sync_api import sync_playwright

    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("--browser needs chromium on PATH")
    args = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run"]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=args)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto("about:blank")
        t0 = time.perf_counter()
        app = AppServer(home, port=0, user=user, services=Services(home, learning=False))
        app.start()
        try:
            app.wait_library(600)
            page.goto(app.url)
            page.wait_for_function(
                "() => document.querySelectorAll('button img[data-ref]').length >= 100",
                timeout=120_000,
            )
            return time.perf_counter() - t0
        finally:
            browser.close()
            app.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=os.environ.get("KURI_CUSTOMIZER_HOME"))
    parser.add_argument("--quick", action="store_true", help="3 repeats instead of 7")
    parser.add_argument("--browser", action="store_true", help="also time headless Chromium")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.data_dir is None:
        parser.error("--data-dir DIR (a data directory with the library built) is required")
    from kuri_customizer.library import clone_data_dir, open_library

    open_library(args.data_dir, build=True, progress=True).close()
    repeats = 3 if args.quick else 7
    rows: dict[str, list[float]] = {
        "server: start → page ready": [],
        "server: open user → 100 options": [],
    }
    if args.browser:
        rows["browser: start → 100 thumbnails"] = []
    for i in range(repeats):
        home = clone_data_dir(Path(args.data_dir), Path(tempfile.mkdtemp(prefix="kuri-bench-app-")))
        try:
            ready, opened = server_run(home, f"bench{i}")
            rows["server: start → page ready"].append(ready)
            rows["server: open user → 100 options"].append(opened)
            if args.browser:
                rows["browser: start → 100 thumbnails"].append(browser_run(home, f"web{i}"))
        finally:
            shutil.rmtree(home, ignore_errors=True)
    print(f"{'metric':36s} {'median s':>9s} {'min s':>7s} {'max s':>7s} {'÷ 5 s':>7s}")
    for name, values in rows.items():
        med = statistics.median(values)
        print(f"{name:36s} {med:9.3f} {min(values):7.3f} {max(values):7.3f} {med / BUDGET_S:7.2f}")
    print(f"({repeats} repeats, {os.cpu_count()} CPUs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
