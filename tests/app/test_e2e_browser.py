"""End to end: the real app server, the real library, MuJoCo, and a headless Chromium.

Choose a user and a signal, search, try on robot (visual, auditory, kinetic), answer a quick
choice, rank five, finalize, restart the server and find the state again. Screenshots go to
``artifacts/`` only: the user guide's pictures come from test_e2e_scenario.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from kuri_customizer.app.session import GALLERY_PAGE
from kuri_customizer.names import BehaviorRef, Modality, Signal

from .conftest import wait_for

if TYPE_CHECKING:
    from playwright.sync_api import FloatRect

pytestmark = [pytest.mark.browser, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "artifacts"
DOCS_IMAGES = REPO / "docs" / "images"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--autoplay-policy=no-user-gesture-required",
]
TIMEOUT_MS = 60_000
OPEN_TIMEOUT_MS = 180_000
"""How long a new page may take to show its first button: headless Chromium parses viser's
client and draws the robot in software WebGL, about 20 s per page at load 7-8 on 2 cores."""


def chromium_path() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.skip("chromium not found on PATH (CI installs it: apt-get install chromium)")
    return path


class Shots:
    """Saves numbered screenshots under artifacts/ (and docs/images/ when asked)."""

    def __init__(self, page) -> None:
        self.page = page
        self.docs = os.environ.get("KURI_DOCS_SCREENSHOTS") == "1"
        ARTIFACTS.mkdir(exist_ok=True)

    def save(self, name: str, *, doc: bool = False) -> Path:
        # The software-WebGL warning of viser is about this headless browser, not the app.
        close = self.page.locator(".mantine-Notification-root").filter(has_text="Software WebGL")
        if close.count():
            close.locator("button").first.click()
            close.wait_for(state="detached", timeout=5_000)
        path = ARTIFACTS / f"app_{name}.png"
        self.page.screenshot(path=str(path))
        if doc and self.docs:
            DOCS_IMAGES.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, DOCS_IMAGES / f"app_{name}.png")
        return path


def field(page, label: str):
    """The input of a viser text field: labels are not linked, so go through the row."""
    row = page.locator("label", has_text=label).locator(
        "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]"
    )
    return row.locator("input").first


def button(page, name: str):
    """The visible button whose text is ``name`` (a regex when it starts with ^)."""
    if name.startswith("^"):
        text = re.compile("^\\s*" + name[1:])
    else:
        text = re.compile(f"^\\s*{re.escape(name)}\\s*$")
    return page.locator("button:visible").filter(has_text=text).first


def shown_refs(page) -> list[str]:
    """The option refs the page shows (visible thumbnails), in display order."""
    return page.locator("button:visible img[data-ref]").evaluate_all(
        "els => els.map(e => e.dataset.ref)"
    )


def wait_until(predicate, timeout: float = 60.0, what: str = "condition"):
    """:func:`conftest.wait_for` with the browser's longer timeout."""
    return wait_for(predicate, timeout, interval=0.1, what=what)


def latest_search(store, user: str, modality) -> list[str]:
    """Waits for the user's newest search list of ``modality``; its refs in display order."""
    sets = wait_until(
        lambda: [
            p for p in store.presented_sets(user=user, modality=modality) if p.context == "search"
        ],
        what=f"{modality.value} list",
    )
    return [str(r) for r in sets[-1].shown]


def screen_box(app_page, canvas_box: FloatRect) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) of the chest screen in a page screenshot.

    Projects the screen's corners with the page's camera (viser: T_world_camera, OpenCV
    axes, vertical fov) onto the canvas.
    """
    import viser.transforms as tf

    cam = app_page.client.camera
    _, pose = app_page.services.robot_model()
    centre = np.asarray(pose["position"], float)
    rot = tf.SO3(np.asarray(pose["wxyz"], float)).as_matrix()
    half = 0.5 * float(pose["size"])
    corners = [
        centre + rot @ np.array([sx * half, sy * half, 0.0]) for sx in (-1, 1) for sy in (-1, 1)
    ]
    r_wc = tf.SO3(np.asarray(cam.wxyz)).as_matrix()
    w, h = canvas_box["width"], canvas_box["height"]
    f = 0.5 * h / np.tan(0.5 * cam.fov)
    pts = []
    for c in corners:
        p = r_wc.T @ (c - np.asarray(cam.position))
        pts.append(
            (canvas_box["x"] + w / 2 + f * p[0] / p[2], canvas_box["y"] + h / 2 + f * p[1] / p[2])
        )
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return int(min(xs)) + 2, int(min(ys)) + 2, int(max(xs)) - 2, int(max(ys)) - 2


def crop(png: bytes, box: tuple[int, int, int, int]) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB").crop(box), dtype=np.int16)


def start_app(home: Path):
    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services

    services = Services(home, backend="mujoco", learning=False)
    app = AppServer(home, port=0, services=services).start()
    assert app.wait_library(600), services.status
    return app


def launch(pw):
    """Debian's headless Chromium with the flags that work on this machine."""
    return pw.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)


def open_page(browser, app, *, downloads: bool = False):
    """A new 1400 x 900 page on ``app``, once its profile field is there."""
    page = browser.new_page(viewport={"width": 1400, "height": 900}, accept_downloads=downloads)
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(app.url)
    button(page, "Open profile").wait_for(timeout=OPEN_TIMEOUT_MS)
    return page


def the_page(app, user: str):
    return wait_until(lambda: (app.page_of(user) or [None])[0], what=f"page of {user}")


def run_e2e(home: Path) -> None:
    """The whole scenario against the data directory ``home`` (holding a built library)."""
    from playwright.sync_api import sync_playwright

    user = "e2e-user"
    app = start_app(home)
    store = app.services.store
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            page = open_page(browser, app)
            shots = Shots(page)
            shots.save("who")

            # Who: a new profile; the explore list of the first modality appears.
            field(page, "New profile name").fill(user)
            button(page, "Open profile").click()
            wait_until(lambda: len(shown_refs(page)) == GALLERY_PAGE, what="the first options")
            server_page = the_page(app, user)
            wait_until(lambda: server_page.session.player is not None, what="the player")

            # Which signal: has item.
            button(page, "has item").click()
            wait_until(lambda: server_page.session.signal == Signal.HAS_ITEM, what="signal")
            wait_until(lambda: "has item" in page.locator("strong").all_inner_texts(), what="bold")

            # Explore visual: search, then the list the page shows is exactly the presented set.
            field(page, "Search words").fill("heart")
            n_sets = len(store.presented_sets(user=user))
            button(page, "Search").click()
            wait_until(lambda: len(store.presented_sets(user=user)) > n_sets, what="search set")
            row = store.presented_sets(user=user, signal=Signal.HAS_ITEM)[-1]
            expected = [str(r) for r in row.shown]
            wait_until(lambda: shown_refs(page) == expected, what="the searched list")
            assert row.context == "search" and 0 < len(expected) <= 100
            shots.save("explore")

            # Try a visual: the chest screen's pixels change while it plays.
            canvas = page.locator("canvas").first.bounding_box()
            assert canvas is not None
            box = screen_box(server_page, canvas)
            before = crop(page.screenshot(), box)
            visual_ref = expected[0]
            page.locator(f'button:visible:has(img[data-ref="{visual_ref}"])').click()
            wait_until(lambda: server_page.scene.frames_shown > 3, what="screen frames")
            # The try loops, so a loaded machine's browser has time to show it.
            wait_until(
                lambda: float(np.abs(crop(page.screenshot(), box) - before).mean()) > 3.0,
                timeout=40.0,
                what="the screen region to change",
            )
            shots.save("visual_try")
            # The try loops: the screen still animates after 3 s.
            time.sleep(3.2)
            n_frames = server_page.scene.frames_shown
            wait_until(lambda: server_page.scene.frames_shown > n_frames + 5, what="a loop")
            # "Look at the screen" brings the camera square in front of it.
            button(page, "Look at the screen").click()
            wait_until(
                lambda: np.allclose(
                    server_page.client.camera.position, server_page.scene.screen_view[0], atol=0.02
                ),
                what="the screen camera",
            )
            shots.save("screen_view")
            button(page, "Reset view").click()
            time.sleep(0.5)
            row = store.presented_sets(user=user, signal=Signal.HAS_ITEM)[-1]
            assert [str(r) for r in row.shown] == expected
            assert [str(r) for r in row.explored] == [visual_ref]
            assert [str(r) for r in row.ignored] == [r for r in expected if r != visual_ref]

            # Auditory: an <audio> with a sound of the behavior's duration.
            def bg(name: str) -> str:
                return button(page, name).evaluate("e => getComputedStyle(e).backgroundColor")

            assert bg("visual") != bg("auditory")  # the chosen modality is marked
            assert bg("has item") != bg("idle")  # and so is the chosen signal
            button(page, "auditory").click()
            wait_until(lambda: server_page.session.modality == Modality.AUDITORY, what="auditory")
            wait_until(lambda: bg("auditory") != bg("visual"), what="auditory marked")
            aud_expected = latest_search(store, user, Modality.AUDITORY)
            wait_until(lambda: shown_refs(page) == aud_expected, what="auditory options")
            sound_ref = aud_expected[0]
            page.locator(f'button:visible:has(img[data-ref="{sound_ref}"])').click()
            audio = page.locator("audio.kuri-audio")
            audio.wait_for(state="attached")
            duration = page.wait_for_function(
                "() => { const a = document.querySelector('audio.kuri-audio');"
                " return a && isFinite(a.duration) && a.duration > 0 ? a.duration : null; }"
            ).json_value()
            expected_s = app.services.load(BehaviorRef.parse(sound_ref)).duration_s
            assert abs(float(duration) - expected_s) < 0.05, (duration, expected_s)
            assert audio.get_attribute("data-ref")
            # The chosen visual stays on the screen while the sound is tried.
            box = screen_box(server_page, canvas)
            time.sleep(1.0)
            lit = [crop(page.screenshot(), box) for _ in range(2)]
            assert max(float(np.abs(x - before).mean()) for x in lit) > 3.0, "screen went blank"

            # Kinetic: the robot's joints move (executed by the physics backend).
            button(page, "kinetic").click()
            wait_until(lambda: server_page.session.modality == Modality.KINETIC, what="kinetic")
            kin_expected = latest_search(store, user, Modality.KINETIC)
            wait_until(lambda: shown_refs(page) == kin_expected, what="kinetic options")
            moving = max(
                kin_expected[:20],
                key=lambda r: float(
                    np.ptp(app.services.load(BehaviorRef.parse(r)).trajectory, axis=0).max()
                ),
            )
            page.locator(f'button:visible:has(img[data-ref="{moving}"])').click()
            wait_until(lambda: server_page.output.max_joint_change > 0.1, what="the head to move")
            wait_until(lambda: "pan" in server_page.joints_md.content, what="joint readout")
            assert "pan" not in server_page.status.content  # internals live in "Advanced"
            # Names a person reads: no visible option label is a raw study string.
            labels = page.locator("button:visible").all_inner_texts()
            raw = [t for t in labels if re.search(r"\w_\w", t)]
            assert not raw, raw[:3]
            kin_name = app.services.behavior(BehaviorRef.parse(moving)).label
            assert kin_name in " ".join(labels) and "_" not in kin_name
            shots.save("kinetic_try")

            # Quick choice: three options, try A, choose B.
            page.get_by_role("tab", name="Quick choice").click()
            button(page, "Show me three options").click()
            button(page, "Choose B").wait_for()
            q_refs = shown_refs(page)
            assert len(q_refs) == 3
            button(page, "Try A").click()
            shots.save("quick_choice")
            n_answers = len(store.query_answers(user=user))
            button(page, "Choose B").click()
            answer = wait_until(
                lambda: store.query_answers(user=user)[n_answers:], what="query answer"
            )[0]
            assert [str(r) for r in answer.options] == q_refs
            assert str(answer.choice) == q_refs[1]
            # The next question comes at once (intended change: the answered set is [-2]).
            queries = wait_until(
                lambda: (
                    (q := [p for p in store.presented_sets(user=user) if p.context == "query"])
                    and len(q) >= 2
                    and q
                ),
                what="the next question",
            )
            assert [str(r) for r in queries[-2].explored] == [q_refs[0]]
            nxt = [str(r) for r in queries[-1].shown]
            wait_until(lambda: shown_refs(page) == nxt, what="the next three on the page")
            assert "Here are three more" in page.locator("body").inner_text()

            # Rank: five options, picked worst (E) to best (A).
            page.get_by_role("tab", name="Rank").click()
            button(page, "Rank five options").click()
            button(page, "Pick E").wait_for()
            r_refs = shown_refs(page)
            assert len(r_refs) == 5
            for letter in "EDCBA":
                button(page, f"Pick {letter}").click()
                time.sleep(0.2)
            shots.save("rank")
            button(page, "Save ranking").click()
            ranking = wait_until(lambda: store.rankings(user=user), what="ranking")[-1]
            assert [str(r) for r in ranking.worst_to_best] == r_refs[::-1]

            # Finalize: keep the visual and the kinetic choice, no sound.
            page.get_by_role("tab", name="Finalize").click()
            button(page, "^Keep visual: ").click()
            button(page, "No auditory").click()
            button(page, "^Keep kinetic: ").click()
            finals = wait_until(
                lambda: (
                    len(store.final_signals(user).get(Signal.HAS_ITEM, {})) == 3
                    and store.final_signals(user)[Signal.HAS_ITEM]
                ),
                what="finalizations",
            )
            assert str(finals[Modality.VISUAL]) == visual_ref
            assert finals[Modality.AUDITORY] is None
            assert finals[Modality.KINETIC] is not None
            button(page, "Play whole signal").click()
            time.sleep(0.5)
            shots.save("finalize")
            text = page.locator("body").inner_text()
            assert "Current signal: has item" in text and "✓ kept" in text
            assert "✗ left out" in text
            n_frames = server_page.scene.frames_shown
            time.sleep(3.0)  # the screen keeps the visual as long as the head moves
            assert server_page.scene.frames_shown > n_frames + 10  # at most 8 a second
            assert server_page.session.player.is_playing
            button(page, "Stop").click()
            page.close()

            # Restart the server: the same user finds the signal, modality and choices again.
            app.stop()
            app = start_app(home)
            page = open_page(browser, app)
            field(page, "New profile name").fill(user)
            button(page, "Open profile").click()
            server_page = the_page(app, user)
            wait_until(lambda: len(shown_refs(page)) > 0, what="options after restart")
            assert server_page.session.signal == Signal.HAS_ITEM
            assert server_page.session.modality == Modality.KINETIC
            page.get_by_role("tab", name="Finalize").click()
            text = page.locator("body").inner_text()
            name = app.services.behavior(BehaviorRef.parse(visual_ref)).name
            assert name in text and "none (left out)" in text
            assert "3/3" in text
            Shots(page).save("resumed", doc=True)
            browser.close()
    finally:
        app.stop()


def test_customize_in_a_real_browser(fresh_home: Path) -> None:
    run_e2e(fresh_home)
