"""The page in a real browser over the fake library (fast): the export download, the gallery's
large previews, the history, undo and compare, the suggestions' words.

Uses only what a person sees (roles, visible text) to drive the page; ``data-ref`` on each
option's preview is the test hook naming the behavior.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

from kuri_customizer.app.session import GALLERY_PAGE
from kuri_customizer.names import Modality, Signal

from . import test_e2e_browser as e2e
from .conftest import wait_for

pytestmark = [pytest.mark.browser]


@pytest.fixture
def browser_app(fake_services):
    from playwright.sync_api import sync_playwright

    from kuri_customizer.app.server import AppServer

    app = AppServer(fake_services.data_dir, port=0, services=fake_services).start()
    try:
        with sync_playwright() as pw:
            browser = e2e.launch(pw)
            page = e2e.open_page(browser, app, downloads=True)
            yield app, page
            browser.close()
    finally:
        app.stop()


def open_profile(app, page, user: str):
    e2e.field(page, "New profile name").fill(user)
    e2e.button(page, "Open profile").click()
    wait_for(lambda: len(e2e.shown_refs(page)) > 0, 60, what="the gallery")
    server_page = e2e.the_page(app, user)
    wait_for(lambda: server_page.session.player is not None, 60, what="the player")
    return server_page


def click_option(page, ref: str) -> None:
    page.locator(f'button:visible:has(img[data-ref="{ref}"])').first.click()


def test_export_downloads_a_valid_bundle(browser_app, tmp_path: Path) -> None:
    from kuri_customizer.export.validate import validate_bundle

    app, page = browser_app
    server_page = open_profile(app, page, "dl-user")
    ref = e2e.shown_refs(page)[0]
    click_option(page, ref)
    wait_for(lambda: server_page.session.candidates[Signal.IDLE], what="a current choice")
    page.get_by_role("tab", name="Finalize").click()
    e2e.button(page, "^Keep visual: ").click()
    wait_for(
        lambda: Modality.VISUAL in app.services.final_signals("dl-user").get(Signal.IDLE, {}),
        what="the kept visual",
    )
    with page.expect_download(timeout=e2e.TIMEOUT_MS) as info:
        e2e.button(page, "Export my signals").click()
    download = info.value
    assert re.search(r"\.(zip|json)$", download.suggested_filename)
    target = tmp_path / download.suggested_filename
    download.save_as(target)
    assert zipfile.is_zipfile(target)
    problems = validate_bundle(target)
    assert not [p for p in problems if p.is_error], problems
    body = page.locator("body").inner_text()
    assert "downloads" in body and str(app.services.data_dir) not in body


def test_gallery_tiles_are_large_readable_and_marked(browser_app) -> None:
    app, page = browser_app
    server_page = open_profile(app, page, "gallery-user")
    refs = e2e.shown_refs(page)
    assert len(refs) == GALLERY_PAGE
    tile = page.locator(f'button:visible:has(img[data-ref="{refs[0]}"])').first
    img = tile.locator("img[data-ref]")
    box, ibox = tile.bounding_box(), img.bounding_box()
    assert box is not None and ibox is not None
    assert ibox["width"] >= 96 and ibox["height"] >= 72, ibox  # a preview, not an icon
    assert box["height"] >= ibox["height"], (box, ibox)  # the tile holds its preview
    name = app.services.behavior(server_page.session.results[Modality.VISUAL].refs[0]).label
    assert name in tile.inner_text()
    # Clicking a tile tries it and marks it as the current choice.
    before = tile.evaluate("e => getComputedStyle(e).backgroundColor")
    other = page.locator(f'button:visible:has(img[data-ref="{refs[1]}"])').first
    obox = other.bounding_box()  # the page-wide style of the first tile holds for the others
    assert obox is not None and obox["height"] >= ibox["height"], obox
    assert other.evaluate("e => getComputedStyle(e).backgroundColor") == before
    tile.click()
    wait_for(lambda: server_page.session.player.plays, what="a try")
    wait_for(
        lambda: tile.evaluate("e => getComputedStyle(e).backgroundColor") != before,
        what="the tried tile marked",
    )
    assert other.evaluate("e => getComputedStyle(e).backgroundColor") == before
    e2e.Shots(page).save("gallery")
    # Keyboard: viser sends no key events, but a tile is a real button: Tab reaches it and
    # Space tries it.
    n = len(server_page.session.player.plays)
    other.focus()
    page.keyboard.press("Space")
    wait_for(lambda: len(server_page.session.player.plays) > n, what="a try by Space")
    assert (
        server_page.session.candidates[Signal.IDLE][Modality.VISUAL]
        == (server_page.session.results[Modality.VISUAL].refs[1])
    )
