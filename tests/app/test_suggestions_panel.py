"""The Suggestions panel follows the answers: the real Suggester behind a real page.

A real ViserServer page (headless websocket client) over the fake library, with the learning
layer's :class:`Suggester` on small seeded features in which the word of each fake behavior
("beep", "chirp", ...) is one feature dimension. A scripted user who always picks "beep" moves
the panel's list without pressing "Show suggestions" again.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from kuri_customizer.app.server import AppServer
from kuri_customizer.names import MODALITIES, BehaviorRef, Modality, Signal
from tests.harness.headless import HeadlessClient

from .conftest import wait_for

N_PER_MODALITY = 150  # FakeLibrary's default
N_WORDS = 10
BEEP = 2  # WORDS[2] == "beep": items i with i % 10 == 2


def _features(seed: int = 0) -> dict[Modality, tuple[list[BehaviorRef], np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = {}
    for m in MODALITIES:
        refs = [BehaviorRef.builtin(m, i) for i in range(N_PER_MODALITY)]
        word = np.eye(N_WORDS)[np.arange(N_PER_MODALITY) % N_WORDS]
        out[m] = (refs, np.c_[2.0 * word, 0.3 * rng.standard_normal((N_PER_MODALITY, 6))])
    return out


@pytest.fixture
def learning_app(fake_services):
    from kuri_customizer.learning.preference.suggest import Suggester

    feats = _features()

    def factory(user: str) -> Suggester:
        return Suggester(
            fake_services.store,
            lambda modality, signal: feats[modality],
            user=user,
            seed=0,
            n_particles=256,
        )

    fake_services.learning = True
    fake_services._suggester_factory = factory
    server = AppServer(fake_services.data_dir, port=0, services=fake_services).start()
    client = HeadlessClient(f"ws://127.0.0.1:{server.port}")
    page = wait_for(lambda: next(iter(server.pages.values()), None))
    wait_for(lambda: page.built and page.session.player is not None)
    yield server, page
    client.close()
    server.stop()
    fake_services.close()


def show_when_ready(page, user: str) -> None:
    """Press "Show suggestions" (the first press may only schedule the warm-up) until a list
    is shown."""
    page.suggest._show()
    if page.session.suggested is None:
        m, services = page.session.modality, page.services
        wait_for(lambda: services.learning_ready(user, page.session.signal, m))
        page.suggest._show()
    assert page.session.suggested is not None


def _suggestion_sets(services, user: str) -> list[list[BehaviorRef]]:
    rows = services.store.presented_sets(user=user, modality=Modality.AUDITORY)
    return [list(p.shown) for p in rows if p.context == "suggestions"]


def _is_beep(ref: BehaviorRef) -> bool:
    return ref.id % N_WORDS == BEEP


def test_the_panel_follows_quick_choice_answers(learning_app) -> None:
    server, page = learning_app
    services = server.services
    page.open_user("gus")
    page.explore.show_modality(Modality.AUDITORY, search=True)
    show_when_ready(page, "gus")
    assert page.suggest.showing is Modality.AUDITORY
    before = list(page.session.suggested.refs)
    assert len(before) == 5 and _suggestion_sets(services, "gus") == [before]
    for i in range(12):
        page.quick._ask()
        options = page.session.quick.refs
        beeps = [j for j, r in enumerate(options) if _is_beep(r)]
        page.quick._answer(beeps[0] if beeps else None)
        # the panel was computed again after the answer, without a press, and it is logged
        shown = _suggestion_sets(services, "gus")
        assert len(shown) == i + 2
        assert shown[-1] == list(page.session.suggested.refs)
    answers = services.store.query_answers(user="gus")
    assert len(answers) == 12 and any(a.choice is not None for a in answers)
    after = list(page.session.suggested.refs)
    assert after != before
    assert sum(map(_is_beep, after)) >= 3, after
    assert sum(map(_is_beep, before)) <= 1


def test_no_refresh_for_another_modality_or_after_a_signal_switch(learning_app) -> None:
    server, page = learning_app
    services = server.services
    page.open_user("hal")
    page.explore.show_modality(Modality.AUDITORY, search=True)
    show_when_ready(page, "hal")
    assert len(_suggestion_sets(services, "hal")) == 1
    page.explore.show_modality(Modality.KINETIC, search=True)  # quick choices are kinetic now
    page.quick._ask()
    assert page.quick.asked is Modality.KINETIC
    page.quick._answer(0)
    assert len(_suggestion_sets(services, "hal")) == 1  # the auditory list stays as it was
    page.explore.show_modality(Modality.AUDITORY, search=True)
    page._signal_clicked(Signal.HAS_INFO)  # a new signal clears the panel
    assert page.suggest.showing is None
    page.quick._ask()
    page.quick._answer(None)
    assert len(_suggestion_sets(services, "hal")) == 1


def test_suggestions_say_so_when_the_learning_layer_is_busy(learning_app) -> None:
    server, page = learning_app
    services = server.services
    page.open_user("ivy")
    show_when_ready(page, "ivy")
    modality = page.session.modality
    held, release = threading.Event(), threading.Event()

    def hold() -> None:  # the background thread preparing another modality's features
        with services._learn_lock:
            held.set()
            release.wait(10)

    t = threading.Thread(target=hold)
    t.start()
    try:
        held.wait(5)
        t0 = time.monotonic()
        msg = services.suggestions("ivy", page.session.signal, modality)
        assert isinstance(msg, str) and "busy" in msg
        assert time.monotonic() - t0 < 5
    finally:
        release.set()
        t.join()
    assert not isinstance(services.suggestions("ivy", page.session.signal, modality), str)
