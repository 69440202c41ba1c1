"""The issue-14 scenario: a person designs all four signals in a real browser, on the real
library with the learning layer on, using only what the page shows (roles and visible text;
``data-ref`` on each option's preview is the test hook naming its behavior).

Search, try each modality, answer quick choices (the next question comes by itself), rank
five, use a suggestion, keep and undo a choice, play the whole signal, export (the browser
receives the file), reload (the profile is back). With ``KURI_DOCS_SCREENSHOTS=1`` the steps'
screenshots go to docs/images/ (docs/user-guide.md shows them).
"""

from __future__ import annotations

import re
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.app.scene import CAMERA_POSITION
from kuri_customizer.app.session import GALLERY_PAGE
from kuri_customizer.names import MODALITIES, Signal

from . import test_e2e_browser as e2e

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(2400)]

RAW = re.compile(r"\w_\w")
"""An underscore-joined study string ("None_shake head no small_None_lin")."""


def tiles(page) -> list[str]:
    """The refs of the visible gallery tiles (their ``data-ref`` hook), in order."""
    return page.locator("button:visible img.kuri-preview").evaluate_all(
        "els => els.map(e => e.dataset.ref)"
    )


def of_modality(page, modality: str) -> bool:
    """The gallery shows options of ``modality`` only (not the last modality's any more)."""
    refs = tiles(page)
    return bool(refs) and all(r.startswith(f"{modality}:") for r in refs)


def bg(page, name: str) -> str:
    btn = page.get_by_role("button", name=name, exact=True).first
    return btn.evaluate("e => getComputedStyle(e).backgroundColor")


def raw_labels(page) -> list[str]:
    """Visible option labels holding a raw study string: every button, and the titles of the
    option cards (Quick choice, Rank); a card's muted subtitle is its detail view."""
    texts = page.locator("button:visible").all_inner_texts()
    texts += page.locator("div[style*='font-weight:600']:visible").all_inner_texts()
    return [t for t in texts if RAW.search(t)]


def brightness(app, ref: str) -> float:
    from kuri_customizer.names import BehaviorRef

    return float(np.asarray(app.services.load(BehaviorRef.parse(ref)).frames).mean())


def tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()


def click(page, name: str) -> None:
    e2e.button(page, name).click()


def wait_text(page, text: str, timeout: float = 60.0) -> None:
    e2e.wait_until(lambda: text in page.locator("body").inner_text(), timeout, what=text)


def test_design_all_four_signals(fresh_home: Path, tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services
    from kuri_customizer.export.validate import validate_bundle

    user = "robin"
    services = Services(fresh_home, backend="mujoco", learning=True)
    services.explore_wait_s = 60.0  # the first gallery waits for the signal's ordering
    app = AppServer(fresh_home, port=0, services=services).start()
    assert app.wait_library(600), services.status
    try:
        with sync_playwright() as pw:
            browser = e2e.launch(pw)
            page = e2e.open_page(browser, app, downloads=True)
            shots = e2e.Shots(page)
            shots.save("who", doc=True)
            e2e.field(page, "New profile name").fill(user)
            click(page, "Open profile")
            e2e.wait_until(lambda: len(tiles(page)) == GALLERY_PAGE, 120, what="the idle gallery")
            server = e2e.the_page(app, user)
            e2e.wait_until(lambda: server.session.player is not None, what="the player")
            galleries = {Signal.IDLE: tiles(page)}
            assert not raw_labels(page)
            shots.save("explore", doc=True)
            # the gallery shows a page of its list; "Show more" adds the next one below
            page.get_by_role("button", name=re.compile(r"^Show \d+ more")).click()
            e2e.wait_until(
                lambda: len(tiles(page)) == 2 * GALLERY_PAGE, what="the next page of options"
            )
            assert tiles(page)[:GALLERY_PAGE] == galleries[Signal.IDLE]
            galleries[Signal.IDLE] = tiles(page)

            # The default gallery follows the signal: searching's differs from idle's.
            click(page, "searching")
            e2e.wait_until(
                lambda: tiles(page) and tiles(page) != galleries[Signal.IDLE],
                120,
                what="the searching gallery",
            )
            galleries[Signal.SEARCHING] = tiles(page)
            assert galleries[Signal.SEARCHING][:12] != galleries[Signal.IDLE][:12]
            assert bg(page, "searching") != bg(page, "idle")  # the signal is marked
            assert bg(page, "visual") != bg(page, "kinetic")  # and the modality

            canvas = page.locator("canvas").first.bounding_box()
            assert canvas is not None
            for n, signal in enumerate(Signal):
                click(page, signal.label)
                e2e.wait_until(lambda s=signal: server.session.signal == s, what="signal")
                first = n == 0
                # Search, then try a visual.
                tab(page, "Explore")
                click(page, "visual")
                e2e.wait_until(lambda: of_modality(page, "visual"), what="visuals")
                time.sleep(0.5)  # the click's own list is logged and shown
                e2e.field(page, "Search words").fill("heart" if first else "")
                n_sets = len(app.services.events.presented_sets(user=user))
                click(page, "Search")
                # the searched gallery, not the one shown before it
                e2e.wait_until(
                    lambda n=n_sets: len(app.services.events.presented_sets(user=user)) > n,
                    what="the search",
                )
                searched = [str(r) for r in app.services.events.presented_sets(user=user)[-1].shown]
                e2e.wait_until(lambda x=searched: tiles(page) == x, what="the searched gallery")
                assert not raw_labels(page), raw_labels(page)[:3]
                box = e2e.screen_box(server, canvas)
                before = e2e.crop(page.screenshot(), box)
                # the brightest of the first tiles, so a screenshot tells it from a dark screen
                ref = max(tiles(page)[:10], key=lambda r: brightness(app, r))
                page.get_by_role("button").filter(
                    has=page.locator(f'img[data-ref="{ref}"]')
                ).click()
                e2e.wait_until(lambda: server.scene.frames_shown > 3, what="screen frames")
                if first:  # a try keeps animating the screen for >= 3 s
                    time.sleep(3.2)
                    k = server.scene.frames_shown
                    e2e.wait_until(lambda k=k: server.scene.frames_shown > k + 5, what="a loop")
                    e2e.wait_until(
                        lambda b=box, x=before: (
                            float(np.abs(e2e.crop(page.screenshot(), b) - x).mean()) > 3.0
                        ),
                        40,
                        what="the screen lit",
                    )
                    shots.save("visual_try", doc=True)
                    # "Look at the screen" shows the animation large; "Reset view" goes back.
                    click(page, "Look at the screen")
                    e2e.wait_until(
                        lambda: np.allclose(
                            server.client.camera.position, server.scene.screen_view[0], atol=0.02
                        ),
                        what="the screen camera",
                    )
                    time.sleep(0.5)
                    shots.save("screen_view", doc=True)
                    click(page, "Reset view")
                    e2e.wait_until(
                        lambda: np.allclose(
                            server.client.camera.position, CAMERA_POSITION, atol=0.02
                        ),
                        what="the default camera",
                    )
                    time.sleep(0.5)
                # A sound: the screen keeps the chosen visual while it plays.
                click(page, "auditory")
                e2e.wait_until(lambda: of_modality(page, "auditory"), what="sounds")
                page.get_by_role("button").filter(
                    has=page.locator("img.kuri-preview")
                ).first.click()
                page.locator("audio.kuri-audio").wait_for(state="attached")
                if first:
                    time.sleep(1.0)
                    lit = float(np.abs(e2e.crop(page.screenshot(), box) - before).mean())
                    assert lit > 3.0, "the screen went blank while a sound plays"
                # A movement.
                click(page, "kinetic")
                e2e.wait_until(lambda: of_modality(page, "kinetic"), what="movements")
                assert not raw_labels(page), raw_labels(page)[:3]
                # the first movement whose name says the head moves (not "Holds its head still")
                page.get_by_role("button").filter(has=page.locator("img.kuri-preview")).filter(
                    has_not_text="head still"
                ).first.click()
                if first:
                    e2e.wait_until(lambda: server.output.max_joint_change > 0.05, what="the head")
                    shots.save("kinetic_try", doc=True)
                # Quick choice (the first two signals): the next question comes by itself.
                if n < 2:
                    tab(page, "Quick choice")
                    click(page, "Show me three options")
                    click(page, "Choose A")
                    wait_text(page, "Here are three more")
                    assert not raw_labels(page), raw_labels(page)[:3]
                if first:
                    shots.save("quick_choice", doc=True)
                    # Rank five.
                    tab(page, "Rank")
                    click(page, "Rank five options")
                    for letter in "EDCBA":
                        click(page, f"Pick {letter}")
                        time.sleep(0.2)
                    assert not raw_labels(page), raw_labels(page)[:3]
                    shots.save("rank", doc=True)
                    click(page, "Save ranking")
                    wait_text(page, "Saved ranking")
                # Keep all three parts.
                tab(page, "Finalize")
                for m in MODALITIES:
                    click(page, f"^Keep {m.value}: ")
                e2e.wait_until(
                    lambda s=signal: len(app.services.final_signals(user).get(s, {})) == 3,
                    what="three kept parts",
                )
                assert not raw_labels(page), raw_labels(page)[:3]
                if first:
                    # Undo the last kept choice (History), then keep it again.
                    tab(page, "History")
                    assert len(page.locator("button:visible img[data-ref]").all()) >= 3
                    click(page, "Undo last kept choice or answer")
                    wait_text(page, "Undone: the kept kinetic choice")
                    assert len(app.services.final_signals(user)[signal]) == 2
                    assert not raw_labels(page), raw_labels(page)[:3]
                    shots.save("history", doc=True)
                    tab(page, "Finalize")
                    click(page, "^Keep kinetic: ")
                    e2e.wait_until(
                        lambda s=signal: len(app.services.final_signals(user)[s]) == 3,
                        what="kept again",
                    )
                if n == 1:  # use a suggestion
                    tab(page, "Suggestions")

                    def shown_whole_signals() -> bool:
                        click(page, "Show suggestions")
                        time.sleep(1.0)
                        return "Use whole signal 1" in page.locator("body").inner_text()

                    e2e.wait_until(shown_whole_signals, 240, what="whole-signal suggestions")
                    assert re.search(
                        r"strong match|good match|possible", page.locator("body").inner_text()
                    )
                    assert not raw_labels(page), raw_labels(page)[:3]
                    shots.save("suggestions", doc=True)
                    click(page, "Use whole signal 1")
                    wait_text(page, "Kept in")
                click(page, "Play whole signal")
                if first:
                    time.sleep(0.5)
                    shots.save("finalize", doc=True)
                click(page, "Stop")
            assert all(len(v) == 3 for v in app.services.final_signals(user).values())
            assert len(app.services.final_signals(user)) == 4
            # Export: the browser receives the bundle.
            tab(page, "Finalize")
            with page.expect_download(timeout=e2e.TIMEOUT_MS) as info:
                click(page, "Export my signals")
            target = tmp_path / info.value.suggested_filename
            info.value.save_as(target)
            assert zipfile.is_zipfile(target)
            assert not [p for p in validate_bundle(target) if p.is_error]
            # Reload: the profile is back.
            page.reload()
            wait_text(page, f"go on as {user}")
            click(page, "Open profile")
            wait_text(page, f"Designing as {user}")
            e2e.wait_until(lambda: len(tiles(page)) > 0, what="the gallery again")
            assert page.locator("body").inner_text().count("3/3") == 4
            shots.save("resumed", doc=True)
            # Robot → Advanced → Simple shading: the robot drawn flat, remembered on reload.
            page.get_by_text("Advanced", exact=True).first.click()
            e2e.field(page, "Simple shading").check()
            server = e2e.the_page(app, user)
            e2e.wait_until(lambda: server.scene is not None and server.scene.simple_shading,
                           what="simple shading")  # fmt: skip
            time.sleep(1.0)  # the new meshes drawn
            shots.save("simple_shading", doc=True)
            page.reload()
            wait_text(page, f"go on as {user}")
            click(page, "Open profile")
            wait_text(page, f"Designing as {user}")
            e2e.wait_until(
                lambda: any(
                    p is not server and p.scene is not None and p.scene.simple_shading
                    for p in app.page_of(user) or []
                ),
                what="simple shading remembered",
            )
            browser.close()
    finally:
        app.stop()
        services.close()
