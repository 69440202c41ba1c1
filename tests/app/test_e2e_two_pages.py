"""Concurrency in a real browser: two tabs of one user and a second user, all at once.

Two tabs on the same user see the same state (a finalization in one shows in the other); two
users never see each other's robot or events; the database holds each page's events under its
own user, and passes SQLite's integrity check afterwards.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer import paths
from kuri_customizer.names import BehaviorRef, Modality

from . import test_e2e_browser as e2e

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def _open_profile(browser, app, user: str):
    page = e2e.open_page(browser, app)
    e2e.field(page, "New profile name").fill(user)
    e2e.button(page, "Open profile").click()
    e2e.wait_until(lambda: len(e2e.shown_refs(page)) > 0, what=f"options for {user}")
    return page


def _progress_row(page, signal_label: str) -> str:
    """The text of the signal's row in the page's progress table."""
    rows = page.locator("tr").filter(has_text=signal_label).all_inner_texts()
    return rows[0] if rows else ""


def test_two_tabs_and_two_users_stay_consistent(fresh_home: Path) -> None:
    from playwright.sync_api import sync_playwright

    app = e2e.start_app(fresh_home)
    store = app.services.store
    try:
        with sync_playwright() as pw:
            browser = e2e.launch(pw)
            alice_1 = _open_profile(browser, app, "alice")
            alice_2 = _open_profile(browser, app, "alice")
            bob = _open_profile(browser, app, "bob")
            e2e.wait_until(lambda: len(app.page_of("alice")) == 2, what="two alice pages")
            server_bob = e2e.the_page(app, "bob")
            server_alice = app.page_of("alice")
            e2e.wait_until(
                lambda: all(p.session.player is not None for p in [*server_alice, server_bob]),
                what="players",
            )
            # Every page has its own robot (scene handles are per client).
            assert len({id(p.scene) for p in [*server_alice, server_bob]}) == 3

            # Each user searches in its own page at the same time.
            def last_id(user: str) -> int:
                return max((p.id for p in store.presented_sets(user=user)), default=0)

            a_before, b_before = last_id("alice"), last_id("bob")
            e2e.field(alice_1, "Search words").fill("bell")
            e2e.field(bob, "Search words").fill("clock")
            e2e.button(alice_1, "Search").click()
            e2e.button(bob, "Search").click()

            def new_search(user: str, after: int):
                sets = [
                    p
                    for p in store.presented_sets(user=user)
                    if p.context == "search" and p.id > after
                ]
                return sets[-1] if sets else None

            a_set = e2e.wait_until(lambda: new_search("alice", a_before), what="alice's search")
            b_set = e2e.wait_until(lambda: new_search("bob", b_before), what="bob's search")
            a_refs = [str(r) for r in a_set.shown]
            b_refs = [str(r) for r in b_set.shown]
            e2e.wait_until(lambda: e2e.shown_refs(alice_1) == a_refs, what="alice's list")
            e2e.wait_until(lambda: e2e.shown_refs(bob) == b_refs, what="bob's list")
            assert a_refs != b_refs

            # Alice tries a visual in tab 1; only tab 1's screen plays, bob's robot stays still.
            page_1 = next(
                p
                for p in server_alice
                if (opts := p.session.results.get(Modality.VISUAL)) is not None
                and opts.presented_id == a_set.id
            )
            others = [p for p in [*server_alice, server_bob] if p is not page_1]
            frames_before = [p.scene.frames_shown for p in others]
            alice_1.locator(f'button:visible:has(img[data-ref="{a_refs[0]}"])').click()
            e2e.wait_until(lambda: page_1.scene.frames_shown > 3, what="alice's screen")
            assert [p.scene.frames_shown for p in others] == frames_before
            row = store.presented_sets(user="alice", signal=page_1.session.signal)[-1]
            assert [str(r) for r in row.explored] == [a_refs[0]]
            assert not [
                p
                for p in store.presented_sets(user="bob")
                if any(str(r) == a_refs[0] for r in p.explored)
            ]

            # Bob moves his head; alice's robots do not move.
            e2e.button(bob, "kinetic").click()
            e2e.wait_until(lambda: server_bob.session.modality == Modality.KINETIC, what="kinetic")
            k_refs = e2e.latest_search(store, "bob", Modality.KINETIC)
            e2e.wait_until(lambda: e2e.shown_refs(bob) == k_refs, what="bob's kinetic options")
            moving = max(
                k_refs[:20],
                key=lambda r: float(
                    np.ptp(app.services.load(BehaviorRef.parse(r)).trajectory, axis=0).max()
                ),
            )
            bob.locator(f'button:visible:has(img[data-ref="{moving}"])').click()
            e2e.wait_until(lambda: server_bob.output.max_joint_change > 0.1, what="bob's head")
            # (a visual-only playback holds the head at neutral; the servo settles by < 0.02 rad)
            assert all(p.output.max_joint_change < 0.02 for p in server_alice), [
                p.output.max_joint_change for p in server_alice
            ]

            # Alice finalizes the visual in tab 1: tab 2 shows it, bob's page does not.
            signal = page_1.session.signal
            alice_1.get_by_role("tab", name="Finalize").click()
            e2e.button(alice_1, "^Keep visual: ").click()
            e2e.wait_until(
                lambda: store.final_signals("alice").get(signal, {}).get(Modality.VISUAL),
                what="alice's finalization",
            )
            label = signal.label
            e2e.wait_until(lambda: "1/3" in _progress_row(alice_2, label), what="tab 2 progress")
            assert "0/3" in _progress_row(bob, label)
            assert store.final_signals("bob").get(signal, {}) == {}
            assert str(store.final_signals("alice")[signal][Modality.VISUAL]) == a_refs[0]
            e2e.Shots(alice_2).save("two_tabs_alice_2")
            e2e.Shots(bob).save("two_users_bob")
            browser.close()
    finally:
        app.stop()

    db = sqlite3.connect(paths.database_path(fresh_home))
    try:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        db.close()
