"""Benchmark: how fast the page answers a person, in a real (headless Chromium) browser.

    .venv/bin/python benchmarks/bench_page_latency.py --data-dir DIR      # 20 rounds each
    .venv/bin/python benchmarks/bench_page_latency.py --quick             # 5 rounds, builds
                                                                          # a library if needed

Times four things a person waits for (medians and p95 over the rounds, milliseconds):

- **try**: a click on a gallery tile → the robot's chest screen shows the first frame of it
  (visual) or its head joints move (kinetic) in the server's scene (the websocket hop to
  the browser on loopback adds ~1 ms; reading the WebGL canvas back is not possible without
  ``preserveDrawingBuffer``);
- **search**: a click on Search → the browser's DOM shows the new gallery (its tiles'
  ``data-ref`` differ);
- **answer**: a click on "Choose A" → the DOM shows the next three options;
- **switch signal**: a click on another signal → the DOM shows that signal's gallery (the
  list the server logged as shown for it, which may hold the same refs as the last one).

Each step is timed two ways, alternating by pairs of rounds (the same load for both):

- **person**: Playwright's ``click()`` — it first waits until the element is visible, stable
  over two animation frames and hit by the pointer, as a real pointer would — and the DOM is
  checked once per animation frame (what a person sees is painted then);
- **event**: the click event dispatched on the element at once (``dispatch_event``) and the DOM
  checked every 10 ms: the page's own latency, without the browser's frame rate.

Headless Chromium draws the 3D view in software (SwiftShader) on this machine's CPU: while a
try loops it draws frame after frame, about 10 a second near idle (100 ms each;
``bench_page_frames.py``), fewer under load, so ``click()``'s two-frame stability wait alone
costs most of a second. A browser with a GPU paints at the
display's rate; the ``event`` rows are the closer estimate of what a person waits there.

With ``--robot stopped`` the robot is stopped (the page's **Stop**) after each try, so
search, answer and switch are timed with a still 3D view (nothing to draw between frames);
the default keeps the try looping while they are timed, as a person who tries and goes on.

With ``--shading simple`` the page draws the robot with its **Simple shading** (Robot →
Advanced; viser's toon material, about half a software-drawn frame) instead of its full look.

A step that takes more than ``SLOW_S`` stops the run and prints every thread's stack.

Targets (issue 14): try ≤ 250 ms p95, search ≤ 500 ms, answer ≤ 500 ms, switch ≤ 1 s. The
machine's load (``/proc/loadavg``) is printed with the table: the numbers are meaningful on a
quiet machine only.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--no-first-run",
    "--autoplay-policy=no-user-gesture-required",
]
SLOW_S = 120.0
"""How long a measured step may take before the run gives up (a slow step is a result)."""
TARGETS_MS = {"try": 250.0, "search": 500.0, "answer": 500.0, "switch signal": 1000.0}
WORDS = {
    "visual": ["heart", "star", "bell", "clock", "sun", "moon", "face", "arrow"],
    "kinetic": ["look", "shake", "blink", "tilt"],
}
"""Search words per modality that find options (a search with none would time nothing: the
DOM check waits for tiles)."""
TILES = "button img.kuri-preview"
"""The gallery's previews (a CSS selector: the page's own ``querySelectorAll`` runs it)."""
QUICK = "button img[data-ref]"
VISIBLE_REFS = (
    "(sel, text) => Array.from(document.querySelectorAll(sel)).filter(e => e.checkVisibility()"
    " && (!text || (e.closest('button')?.innerText || '').includes(text)))"
    ".map(e => e.dataset.ref).join(',')"
)
"""JS: the ``data-ref`` of the visible elements matching ``sel`` (inside a button holding
``text``, when given), joined by commas."""
REFS_JS = f"([sel, text]) => ({VISIBLE_REFS})(sel, text)"


class Wire:
    """What the server does for one measured step of one page (the benchmark only).

    It wraps the page client's viser connection (``queue_message`` and the incoming-message
    handler, looked up per call) and the page's callback lock (``Page._lock``, which
    :meth:`Page.guard` takes around every callback: the wrapper keeps the same lock and
    notes when the first callback after the click waited for it, got it and let it go).
    GUI messages count only when the callback's thread queued them: the robot's status line
    and joint readout, updated 5 times a second from the player while a try loops, are not
    the step's (they went in ``other``, with the scene's messages).
    """

    def __init__(self, page) -> None:
        conn = page.client._websock_connection
        queue, handle = conn.queue_message, conn._handle_incoming_message
        wire = self
        self.start()

        def queue_message(message) -> None:
            if threading.get_ident() == wire.thread and type(message).__name__.startswith("Gui"):
                wire.gui.append(message)
            else:
                wire.other += 1
            queue(message)

        async def handle_incoming(client_id, message) -> None:
            if type(message).__name__.startswith("Gui") and not wire.arrived:
                wire.arrived = time.perf_counter()
            await handle(client_id, message)

        class Lock:
            def __init__(self, lock) -> None:
                self.lock = lock
                self.depth: dict[int, int] = {}

            def __enter__(self):
                me = threading.get_ident()
                t = time.perf_counter()
                got = self.lock.__enter__()
                depth = self.depth.get(me, 0)
                self.depth[me] = depth + 1
                first = wire.arrived and not wire.thread and depth == 0
                if first and not threading.current_thread().name.startswith("kuri-"):
                    wire.thread, wire.called, wire.got = me, t, time.perf_counter()
                return got

            def __exit__(self, *exc):
                me = threading.get_ident()
                self.depth[me] -= 1
                if me == wire.thread and self.depth[me] == 0 and not wire.done:
                    wire.done = time.perf_counter()
                return self.lock.__exit__(*exc)

        conn.queue_message = queue_message
        conn._handle_incoming_message = handle_incoming
        page._lock = Lock(page._lock)

    def start(self) -> None:
        self.arrived = self.called = self.got = self.done = 0.0
        self.thread = 0
        self.gui: list = []
        self.other = 0

    def nbytes(self) -> int:
        import msgspec

        return sum(len(msgspec.msgpack.encode(m.as_serializable_dict())) for m in self.gui)


SPLIT = (
    "to server",
    "to callback",
    "lock wait",
    "callback",
    "to DOM",
    "server cpu",
    "gui msgs",
    "gui kB",
)
"""Per step of the ``event`` rows (ms unless said): click dispatched → click at the server's
event loop (the browser's main thread runs the click and the websocket send: it is busy
drawing the 3D view in software while a try loops) → the callback starts (viser's thread
pool) → it got the page's lock → it returned (the page's Python) → the DOM shows the result
(websocket, React, layout, and the 10 ms polling); the server process's CPU time over the
step (all its threads, the robot's stream included); the callback's GUI messages and their
msgpack kilobytes (before viser's zstd)."""


def p95(xs: list[float]) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]


def wait(cond, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            import faulthandler

            faulthandler.dump_traceback(all_threads=True)  # where the server's threads wait
            raise TimeoutError("condition not met")
        time.sleep(0.002)


def button(page, name: str):
    return page.get_by_role("button", name=name, exact=True).first


def open_profile(browser, app, user: str):
    """A new 1400 × 900 tab of ``app`` (an AppServer) with the new profile ``user`` open and
    its gallery shown, and the server's page of that tab."""
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.set_default_timeout(120_000)
    page.goto(app.url)
    button(page, "Open profile").wait_for()
    page.locator("label", has_text="New profile name").locator(
        "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]"
    ).locator("input").first.fill(user)
    button(page, "Open profile").click()
    page.wait_for_function(f"() => ({VISIBLE_REFS})('{TILES}', '').length > 0")
    server = next(p for p in app.pages.values() if p.session.user == user)
    return page, server


def refs(page, selector: str, text: str = "") -> str:
    return page.evaluate(REFS_JS, [selector, text])


MODES = ("person", "event")
"""How a measured click is made and the DOM checked (see the module docstring)."""


def press(locator, mode: str) -> None:
    if mode == "event":
        locator.dispatch_event("click")
    else:
        locator.click()


def dom_changes(
    page, selector: str, before: str, timeout_ms: float = 60_000, text: str = "",
    mode: str = "person",
) -> None:  # fmt: skip
    page.wait_for_function(
        f"([sel, text, before]) => {{ const r = ({VISIBLE_REFS})(sel, text);"
        " return r.length > 0 && r !== before; }",
        arg=[selector, text, before],
        timeout=timeout_ms,
        polling="raf" if mode == "person" else 10,
    )


Split = dict[str, list[tuple[float, ...]]]


def run(
    home: Path,
    rounds: int,
    modes: tuple[str, ...] = MODES,
    robot: str = "looping",
    shading: str = "full",
) -> tuple[dict[tuple[str, str], list[float]], Split]:
    from playwright.sync_api import sync_playwright

    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services
    from kuri_customizer.names import SIGNALS, Modality

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("chromium not found on PATH")
    services = Services(home, backend="mujoco", learning=True)
    explore_wait_s = services.explore_wait_s
    services.explore_wait_s = 60.0
    app = AppServer(home, port=0, services=services).start()
    out: dict[tuple[str, str], list[float]] = {(k, m): [] for k in TARGETS_MS for m in MODES}
    split: Split = {k: [] for k in TARGETS_MS}
    try:
        assert app.wait_library(900), services.status
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            page, server = open_profile(browser, app, "bench")
            store = services.store
            assert store is not None
            wait(lambda: server.session.player is not None)
            if shading == "simple":  # as the Advanced fold's switch does
                server.guard(lambda: server.set_display("simple_shading", True))()
            # warm every signal's ordering once (a fresh install's first lists)
            for s in SIGNALS[1:] + SIGNALS[:1]:
                before = refs(page, TILES)
                button(page, s.label).click()
                dom_changes(page, TILES, before, 180_000)
            # measured with the product's own wait for a signal's ordering (the warm-up above
            # waited longer so that each first list is the learned one)
            services.explore_wait_s = explore_wait_s
            wire = Wire(server)

            def begin() -> tuple[float, float]:
                wire.start()
                return time.perf_counter(), time.process_time()

            def record(what: str, how: str, t0: float, c0: float) -> None:
                t1, c1 = time.perf_counter(), time.process_time()
                out[what, how].append(1000 * (t1 - t0))
                if how == "event" and wire.arrived and wire.done:
                    split[what].append(
                        (
                            1000 * (wire.arrived - t0),
                            1000 * (wire.called - wire.arrived),
                            1000 * (wire.got - wire.called),
                            1000 * (wire.done - wire.got),
                            1000 * (t1 - wire.done),
                            1000 * (c1 - c0),
                            float(len(wire.gui)),
                            wire.nbytes() / 1000,
                        )
                    )

            search = (
                page.locator("label", has_text="Search words")
                .locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")
                .locator("input")
                .first
            )
            for i in range(rounds):
                how = modes[(i // 2) % len(modes)]
                # try (visual, then kinetic on odd rounds)
                m = Modality.VISUAL if i % 2 == 0 else Modality.KINETIC
                if server.session.modality != m:
                    before = refs(page, TILES)
                    button(page, m.value).click()
                    dom_changes(page, TILES, before)
                scene, output = server.scene, server.output
                assert scene is not None and output is not None
                n0 = scene.frames_shown
                output.max_joint_change = 0.0
                tile = page.locator("button:visible:has(img.kuri-preview)").nth(i % 10)
                t0, c0 = begin()
                press(tile, how)
                if m is Modality.VISUAL:
                    wait(lambda n0=n0, sc=scene: sc.frames_shown > n0, SLOW_S)
                else:
                    wait(lambda o=output: o.max_joint_change > 1e-3, SLOW_S)
                record("try", how, t0, c0)
                if robot == "stopped":
                    button(page, "Stop").click()
                    player = server.session.player
                    wait(lambda p=player: p is None or not p.is_playing, SLOW_S)
                    time.sleep(0.3)  # the last frames drawn
                # search
                words = WORDS[m.value]
                search.fill(words[i % len(words)] if i % 3 else "")
                before = refs(page, TILES)
                t0, c0 = begin()
                press(button(page, "Search"), how)
                try:
                    dom_changes(page, TILES, before, 10_000, mode=how)
                    record("search", how, t0, c0)
                except Exception:  # the same list (a word with the same results): skip
                    pass
                # answer → next question
                page.get_by_role("tab", name="Quick choice").click()
                if not page.get_by_role("button", name="Choose A").count():
                    button(page, "Show me three options").click()
                    button(page, "Choose A").wait_for()
                before = refs(page, QUICK, "Try")
                t0, c0 = begin()
                press(button(page, "Choose A"), how)
                dom_changes(page, QUICK, before, 1000 * SLOW_S, text="Try", mode=how)
                record("answer", how, t0, c0)
                page.get_by_role("tab", name="Explore").click()
                # switch signal
                # (the new signal's list may hold the same refs as the last: wait for the list
                # the server logged as shown, then for the DOM to show exactly it)
                s = SIGNALS[(SIGNALS.index(server.session.signal) + 1) % len(SIGNALS)]
                n_sets = len(store.presented_sets(user="bench"))
                t0, c0 = begin()
                press(button(page, s.label), how)
                wait(lambda n=n_sets: len(store.presented_sets(user="bench")) > n, SLOW_S)
                shown = ",".join(str(r) for r in store.presented_sets(user="bench")[-1].shown)
                page.wait_for_function(
                    f"([sel, want]) => ({VISIBLE_REFS})(sel, '') === want",
                    arg=[TILES, shown],
                    timeout=1000 * SLOW_S,
                    polling="raf" if how == "person" else 10,
                )
                record("switch signal", how, t0, c0)
            browser.close()
    finally:
        app.stop()
        services.close()
    return out, split


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=None, help="a data dir with the library")
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--quick", action="store_true", help="5 rounds")
    parser.add_argument(
        "--modes", choices=("both", *MODES), default="both", help="which click rows to time"
    )
    parser.add_argument(
        "--robot",
        choices=("looping", "stopped"),
        default="looping",
        help="keep each try looping while the next steps are timed, or stop it first",
    )
    parser.add_argument(
        "--shading",
        choices=("full", "simple"),
        default="full",
        help="the robot's full look, or the page's Simple shading",
    )
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    rounds = 5 if args.quick else args.rounds
    from kuri_customizer.library import clone_data_dir, open_library

    tmp = Path(tempfile.mkdtemp(prefix="kuri-bench-latency-"))
    try:
        if args.data_dir is None:
            lib = open_library(tmp / "lib", build=True, progress=False, workers=2)
            lib.close()
            source = tmp / "lib"
        else:
            source = args.data_dir
        home = clone_data_dir(Path(source), tmp / "home")
        load_before = Path("/proc/loadavg").read_text().strip()
        cpu0 = time.process_time()
        wall0 = time.perf_counter()
        out, split = run(
            home,
            rounds,
            MODES if args.modes == "both" else (args.modes,),
            robot=args.robot,
            shading=args.shading,
        )
        cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
        load_after = Path("/proc/loadavg").read_text().strip()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"robot: {args.robot}   shading: {args.shading}   rounds: {rounds}")
    print(f"load before: {load_before}   after: {load_after}   cores: {os.cpu_count()}")
    print(f"this process (server + driver): {cpu_s:.1f} s CPU over {wall_s:.1f} s wall")
    print(f"{'what':<14} {'click':<7} {'n':>3} {'median ms':>10} {'p95 ms':>8} {'target':>7}  ok")
    ok = True
    for (what, how), xs in out.items():
        if not xs and args.modes != "both" and how != args.modes:
            continue
        if not xs:
            print(f"{what:<14} {how:<7} {0:>3} {'-':>10} {'-':>8} {TARGETS_MS[what]:>7.0f}  -")
            continue
        med, hi = statistics.median(xs), p95(xs)
        good = hi <= TARGETS_MS[what]
        ok &= good
        print(
            f"{what:<14} {how:<7} {len(xs):>3} {med:>10.0f} {hi:>8.0f} {TARGETS_MS[what]:>7.0f}  "
            f"{'yes' if good else 'NO'}"
        )
    print("\nwhere an event row's time goes (medians over its rounds; see SPLIT):")
    print(f"{'what':<14} {'n':>3} " + " ".join(f"{h:>10}" for h in SPLIT))
    for what, rows in split.items():
        if rows:
            cols = [statistics.median(c) for c in zip(*rows, strict=True)]
            print(f"{what:<14} {len(rows):>3} " + " ".join(f"{c:>10.0f}" for c in cols))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
