"""End to end: a scripted "bell" lover answers quick choices in a real browser.

The real app server with the learning layer on (``Services(home, learning=True)``), the real
library and the app's default auditory features (the self-supervised autoencoder next to the
tags' embedding), MuJoCo and a headless Chromium. The profile exists and was last on the
auditory list (its stored page state), so opening it prepares only the auditory features
rather than first the visual ones (a minute of background work on a new install). The user reads the Suggestions panel, answers 15 quick choices of the
auditory modality — the option tagged "bell" when one is shown, else "none of these" — and
reads the panel again. Which option is a bell is decided on the test side from the refs the
page shows (``data-ref`` of each option's thumbnail) and the library's tags: the page shows
names ("Ding-dong, low slow (pure)"), not tags. Screenshots: ``artifacts/app_bell_before.png``
and ``app_bell_after.png`` (and ``docs/images/`` with ``KURI_DOCS_SCREENSHOTS=1``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from kuri_customizer.names import Modality, Signal

from . import test_e2e_browser as e2e

pytestmark = [pytest.mark.browser, pytest.mark.slow]


USER = "bell-lover"
TAG = "bell"
SIGNAL = Signal.HAS_INFO
N_ANSWERS = 15


@dataclass
class Reading:
    """What the scripted user saw and did."""

    before: list[str] = field(default_factory=list)
    """Refs of the Suggestions panel before the answers, top first."""
    before_names: list[str] = field(default_factory=list)
    after: list[str] = field(default_factory=list)
    after_names: list[str] = field(default_factory=list)
    asked: list[list[str]] = field(default_factory=list)
    clicked: list[str | None] = field(default_factory=list)
    """The ref chosen, None for "none of these"."""
    bell: set[str] = field(default_factory=set)
    """Every auditory ref tagged "bell"."""
    n_items: int = 0
    stored: list[tuple[list[str], str | None]] = field(default_factory=list)
    """The quick-choice answers in the store: (options, choice or None)."""
    shots: list[Path] = field(default_factory=list)
    seconds: float = 0.0


def _panel(page) -> tuple[list[str], list[str]]:
    """(refs, button texts) of the suggestions on display, top first."""
    buttons = page.locator("button:visible:has(img[data-ref])")
    refs = buttons.locator("img[data-ref]").evaluate_all("els => els.map(e => e.dataset.ref)")
    return refs, [t.strip() for t in buttons.all_inner_texts()]


def _suggestion_sets(store) -> list[list[str]]:
    rows = store.presented_sets(user=USER, signal=SIGNAL, modality=Modality.AUDITORY)
    return [[str(r) for r in p.shown] for p in rows if p.context == "suggestions"]


def _read_panel(page, store, n_sets: int) -> tuple[list[str], list[str]]:
    """Wait until the panel shows the ``n_sets``-th suggestions list logged; read it."""
    page.get_by_role("tab", name="Suggestions").click()
    sets = e2e.wait_until(
        lambda: (s := _suggestion_sets(store)) and len(s) >= n_sets and s,
        what=f"suggestions list {n_sets}",
    )
    e2e.wait_until(lambda: _panel(page)[0] == sets[-1], what="the panel to show the list")
    return _panel(page)


@pytest.fixture(scope="module")
def reading(pretrained_copier, tmp_path_factory) -> Reading:
    from playwright.sync_api import sync_playwright

    from kuri_customizer.app.server import AppServer
    from kuri_customizer.app.services import Services

    home = pretrained_copier(tmp_path_factory.mktemp("e2e_bell") / "home")
    t0 = time.perf_counter()
    services = Services(home, backend="mujoco", learning=True)
    app = AppServer(home, port=0, services=services).start()
    out = Reading()
    try:
        assert app.wait_library(600), services.status
        store = services.events
        lib = services.catalog
        out.bell = {str(r) for r in lib.refs(Modality.AUDITORY) if TAG in lib.get(r).tags}
        out.n_items = lib.count(Modality.AUDITORY)
        store.user(USER, create=True)
        store.set_ui_state(USER, {"modality": Modality.AUDITORY.value})
        with sync_playwright() as pw:
            browser = e2e.launch(pw)
            page = e2e.open_page(browser, app)
            shots = e2e.Shots(page)
            e2e.field(page, "New profile name").fill(USER)
            e2e.button(page, "Open profile").click()
            e2e.wait_until(lambda: len(e2e.shown_refs(page)) > 0, what="the options")
            server_page = e2e.the_page(app, USER)
            e2e.button(page, SIGNAL.label).click()
            e2e.wait_until(lambda: server_page.session.signal == SIGNAL, what="the signal")
            e2e.button(page, "auditory").click()
            e2e.wait_until(
                lambda: server_page.session.modality == Modality.AUDITORY, what="auditory"
            )
            sounds = e2e.latest_search(store, USER, Modality.AUDITORY)
            e2e.wait_until(lambda: e2e.shown_refs(page) == sounds, what="auditory options")

            # Suggestions before any answer (the first press may only start the warm-up).
            page.get_by_role("tab", name="Suggestions").click()
            e2e.button(page, "Show suggestions").click()
            e2e.wait_until(
                lambda: services.learning_ready(USER, SIGNAL, Modality.AUDITORY),
                timeout=600,
                what="the learning layer",
            )
            if not _suggestion_sets(store):
                e2e.button(page, "Show suggestions").click()
            out.before, out.before_names = _read_panel(page, store, 1)
            out.shots.append(shots.save("bell_before", doc=True))

            # 15 quick choices, answered like the bell lover; the panel follows each answer.
            page.get_by_role("tab", name="Quick choice").click()
            for i in range(N_ANSWERS):
                if i == 0:  # after an answer the next question comes by itself
                    e2e.button(page, "Show me three options").click()
                q_set = e2e.wait_until(
                    lambda n=i + 1: (
                        (q := [p for p in store.presented_sets(user=USER) if p.context == "query"])[
                            n - 1 :
                        ]
                        and len(q) >= n
                        and q[-1]
                    ),
                    what=f"quick choice {i + 1}",
                )
                options = [str(r) for r in q_set.shown]
                e2e.wait_until(lambda o=options: e2e.shown_refs(page) == o, what="3 options")
                e2e.button(page, "Choose C").wait_for()
                bells = [j for j, r in enumerate(options) if r in out.bell]
                n_answers = len(store.query_answers(user=USER))
                if bells:
                    e2e.button(page, f"Choose {'ABC'[bells[0]]}").click()
                else:
                    e2e.button(page, "None of these").click()
                e2e.wait_until(
                    lambda n=n_answers: len(store.query_answers(user=USER)) > n, what="answer"
                )
                e2e.wait_until(
                    lambda n=i + 2: len(_suggestion_sets(store)) >= n,
                    what=f"the suggestions after answer {i + 1}",
                )
                out.asked.append(options)
                out.clicked.append(options[bells[0]] if bells else None)

            out.after, out.after_names = _read_panel(page, store, N_ANSWERS + 1)
            out.shots.append(shots.save("bell_after", doc=True))
            out.stored = [
                ([str(x) for x in a.options], None if a.choice is None else str(a.choice))
                for a in store.query_answers(user=USER, signal=SIGNAL, modality=Modality.AUDITORY)
            ]
            browser.close()
    finally:
        app.stop()
        services.close()
    out.seconds = time.perf_counter() - t0
    return out


def _n_bell(reading: Reading, refs: list[str]) -> int:
    return sum(r in reading.bell for r in refs)


def test_the_suggestions_panel_follows_the_quick_choice_answers(reading) -> None:
    r = reading
    print(
        f"\nbefore ({_n_bell(r, r.before)} bell): {r.before_names}\n"
        f"after ({_n_bell(r, r.after)} bell): {r.after_names}\n"
        f"bell options shown {sum(x in r.bell for q in r.asked for x in q)}/{3 * N_ANSWERS}, "
        f"chosen {sum(c is not None for c in r.clicked)}; {r.seconds:.0f} s"
    )
    assert len(r.bell) == 72 and r.n_items == 972
    assert len(r.before) == 5 and len(r.after) == 5
    assert len(r.before_names) == 5 and all(n for n in r.after_names)
    # Before any answer the panel shows what fits has_info (the signal prior): doorbells are
    # has_info sounds, so up to three of the five may be bells; no more, as two ding-dongs
    # differing only in timbre are never both shown.
    assert _n_bell(r, r.before) <= 3
    assert r.after != r.before  # the panel changed with the answers
    assert len(r.asked) == N_ANSWERS and all(len(set(q)) == 3 for q in r.asked)
    # what the page clicked is what the store holds; "none of these" is stored as None
    assert r.stored == list(zip(r.asked, r.clicked, strict=True))
    assert all((c is None) == (not set(q) & r.bell) for q, c in r.stored)
    none_options = {x for q, c in zip(r.asked, r.clicked, strict=True) if c is None for x in q}
    assert not none_options & set(r.after)  # "none of these" options are never suggested
    assert all(p.is_file() and p.stat().st_size > 10_000 for p in r.shots)


def test_after_15_answers_the_panel_lists_three_bells(reading) -> None:
    r = reading
    assert _n_bell(r, r.after) >= 3, r.after_names
    assert _n_bell(r, r.after) / 5 > 3 * len(r.bell) / r.n_items  # far above the base rate
