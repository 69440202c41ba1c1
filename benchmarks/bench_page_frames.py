"""Benchmark: what one frame of the page's 3D view costs a browser without a GPU, by lighting.

    .venv/bin/python benchmarks/bench_page_frames.py --data-dir DIR
    .venv/bin/python benchmarks/bench_page_frames.py --data-dir DIR --seconds 3 --repeats 1

viser draws the 3D view on demand: a frame when the scene changes. While a try loops, the
robot's joints change 30 times a second and the chest screen 8 times, so a browser that draws
in software (headless Chromium here: SwiftShader on the CPU) draws frame after frame, and every
click and GUI update of the page waits for the frame in progress. This benchmark opens the
page in a real headless Chromium, starts a looping try (kinetic, then visual), and for each
lighting measures over ``--seconds``, in the page:

- **frame ms**: the median interval between animation frames (a request-animation-frame loop
  of the benchmark's own, which runs as soon as the main thread is free: while the view is
  drawn continuously, it is the frame time);
- **fps**: those frames per second;
- **busy**: the share of the time the main thread spent in tasks longer than 50 ms (the
  browser's "long tasks").

Lightings: the page's default (viser's default lights without shadows, the environment map),
with shadows (the **Shadows** switch of the page's Advanced fold), the robot in **Simple
shading** (the fold's other switch: viser's toon material), and without the environment map
(not offered by the page: the robot then looks grey and flat; shown for what it would buy).
Each lighting is measured ``--repeats`` times in turn. The load (``/proc/loadavg``) is printed:
the numbers mean something on a quiet machine only.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_page_latency import (  # noqa: E402
    CHROMIUM_ARGS,
    TILES,
    VISIBLE_REFS,
    button,
    open_profile,
)

MEASURE_JS = """async (ms) => {
  let frames = 0, busy = 0;
  const gaps = [];
  const obs = new PerformanceObserver((l) => { for (const e of l.getEntries()) busy += e.duration; });
  obs.observe({ type: "longtask", buffered: false });
  let last = performance.now(), run = true;
  const tick = (t) => { frames++; gaps.push(t - last); last = t; if (run) requestAnimationFrame(tick); };
  requestAnimationFrame(tick);
  await new Promise((r) => setTimeout(r, ms));
  run = false;
  obs.disconnect();
  gaps.sort((a, b) => a - b);
  return { fps: frames / (ms / 1000), busy: busy / ms, frame: gaps[Math.floor(gaps.length / 2)] };
}"""
"""JS: frames per second, long-task share and median frame interval over ``ms``."""

LIGHTINGS = ("default (no shadows)", "shadows on", "simple shading", "no environment map")


def light(page, lighting: str) -> None:
    """Put ``lighting`` on the server page ``page``'s scene."""
    page.scene.set_shadows(lighting == "shadows on")
    page.scene.set_simple_shading(lighting == "simple shading")
    if lighting == "no environment map":
        page.client.scene.configure_environment_map(None)
    else:
        page.client.scene.configure_environment_map()  # viser's default map


def run(home: Path, seconds: float, repeats: int) -> dict[tuple[str, str], list[dict]]:
    from playwright.sync_api import sync_playwright

    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("chromium not found on PATH")
    services = Services(home, backend="mujoco", learning=False)
    app = AppServer(home, port=0, services=services).start()
    out: dict[tuple[str, str], list[dict]] = {}
    try:
        assert app.wait_library(900), services.status
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            tab, page = open_profile(browser, app, "frames")
            idle = tab.evaluate(MEASURE_JS, int(1000 * seconds))
            out["nothing playing", "default (no shadows)"] = [idle]
            for modality in ("kinetic", "visual"):
                before = tab.evaluate(f"() => ({VISIBLE_REFS})('{TILES}', '')")
                button(tab, modality).click()
                tab.wait_for_function(
                    f"(b) => {{ const r = ({VISIBLE_REFS})('{TILES}', ''); return r && r !== b; }}",
                    arg=before,
                )
                tab.locator("button:visible:has(img.kuri-preview)").nth(1).click()
                time.sleep(2.0)
                for _ in range(repeats):
                    for lighting in LIGHTINGS:
                        light(page, lighting)
                        time.sleep(1.5)  # the new lighting's first frames (shaders compiled)
                        key = (f"{modality} try looping", lighting)
                        out.setdefault(key, []).append(
                            tab.evaluate(MEASURE_JS, int(1000 * seconds))
                        )
                light(page, LIGHTINGS[0])
            browser.close()
    finally:
        app.stop()
        services.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, required=True, help="a data dir with the library")
    parser.add_argument("--seconds", type=float, default=5.0, help="each measurement's length")
    parser.add_argument("--repeats", type=int, default=2, help="measurements per lighting")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    from kuri_customizer.library import clone_data_dir

    tmp = Path(tempfile.mkdtemp(prefix="kuri-bench-frames-"))
    try:
        home = clone_data_dir(args.data_dir, tmp / "home")
        load_before = Path("/proc/loadavg").read_text().strip()
        out = run(home, args.seconds, args.repeats)
        load_after = Path("/proc/loadavg").read_text().strip()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"load before: {load_before}   after: {load_after}   cores: {os.cpu_count()}")
    print(
        f"{'what':<20} {'lighting':<22} {'n':>2} {'frame ms':>9} {'fps':>6} {'busy':>6}  vs default"
    )
    base: dict[str, float] = {}
    for (what, lighting), rows in out.items():
        frame = statistics.median(r["frame"] for r in rows)
        fps = statistics.median(r["fps"] for r in rows)
        busy = statistics.median(r["busy"] for r in rows)
        if lighting == LIGHTINGS[0]:
            base[what] = frame
        ratio = f"{frame / base[what]:.2f}×" if what in base and base[what] > 0 else "-"
        print(
            f"{what:<20} {lighting:<22} {len(rows):>2} {frame:>9.0f} {fps:>6.1f} {busy:>6.2f}"
            f"  {ratio}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
