"""The gallery's diverse default list, the five to rank, the suggestions' words and whole
signals, the history, undo and "use" — on a real page (headless client) over the fake
library with the real Suggester (see test_suggestions_panel)."""

from __future__ import annotations

from dataclasses import dataclass

from kuri_customizer.app import gallery
from kuri_customizer.names import MODALITIES, BehaviorRef, Modality, Signal

from .conftest import wait_for
from .test_suggestions_panel import learning_app, show_when_ready

__all__ = ["learning_app"]  # the fixture, imported

V = [BehaviorRef.builtin(Modality.VISUAL, i) for i in range(40)]


@dataclass
class _S:
    ref: BehaviorRef


class StubSuggester:
    """``top``: near-duplicates first (0, 1, 2, ...); ``suggest``: a spread head."""

    def top(self, signal: Signal, modality: Modality, n: int) -> list[BehaviorRef]:
        return V[:n]

    def suggest(self, signal: Signal, modality: Modality, *, top: int, **kw: object) -> list[_S]:
        return [_S(V[i]) for i in range(0, 40, 3)][:top]


def test_default_gallery_puts_the_diverse_head_first() -> None:
    refs = gallery.default_refs(StubSuggester(), Signal.IDLE, Modality.VISUAL, 30)
    head = [V[i] for i in range(0, 36, 3)]
    assert refs[: gallery.FIRST_SCREEN] == head
    assert len(refs) == 30 and len(set(refs)) == 30
    assert refs[gallery.FIRST_SCREEN :] == [r for r in V if r not in head][:18]


def test_match_words() -> None:
    assert gallery.match_word(0.995) == "strong match"
    assert gallery.match_word(0.97) == "good match"
    assert gallery.match_word(0.5) == "possible"


def _ready(page, user: str, m: Modality) -> None:
    services = page.services
    services.learned(user, page.session.signal, m, lambda s: None)
    wait_for(lambda: services.learning_ready(user, page.session.signal, m), 60, what="ready")


def test_rank_five_are_informative_not_the_list_top(learning_app) -> None:
    server, page = learning_app
    page.open_user("rita")
    _ready(page, "rita", page.session.modality)
    top5 = page.session.results[page.session.modality].refs[:5]
    state = page.session.new_ranking()
    refs = state.options.refs
    assert len(set(refs)) == 5 and refs != top5
    # what the model asks is what was logged as shown
    row = server.services.store.presented_sets(user="rita", context="ranking")[-1]
    assert list(row.shown) == refs


def test_history_replay_and_undo(learning_app) -> None:
    server, page = learning_app
    store = server.services.store
    page.open_user("hugo")
    shown = page.session.results[page.session.modality].refs
    for ref in shown[:3]:
        page.explore._try(ref)
    hist = [r for r, _ in page.session.history()]
    assert hist == list(reversed(shown[:3]))  # newest first
    assert len(page.history._choices) == 3  # the compare menus hold them
    page.history._replay(shown[0])
    assert page.session.candidates[page.session.signal][shown[0].modality] == shown[0]
    # keep, then undo: the signal has no kept visual again
    page.final._keep(shown[0].modality)
    assert shown[0].modality in store.final_signals("hugo")[page.session.signal]
    page.history._undo()
    assert store.final_signals("hugo").get(page.session.signal, {}) == {}
    assert "Undone: the kept" in page.history.undo_md.content
    # answer, then undo: the answer row is gone
    page.quick._ask()
    page.quick._answer(0)
    assert len(store.query_answers(user="hugo")) == 1
    page.history._undo()
    assert store.query_answers(user="hugo") == []
    page.history._undo()
    assert page.history.undo_md.content == "Nothing to undo for this signal."
    # compare: A then B plays A, then B
    page.history.a_dd.value, page.history.b_dd.value = list(page.history._choices)[:2]
    player = page.session.player
    n = len(player.plays)
    page.history._play_ab()
    wait_for(lambda: len(player.plays) >= n + 2, 10, what="B after A")


def test_suggestions_words_whole_signals_and_use(learning_app) -> None:
    server, page = learning_app
    store = server.services.store
    page.open_user("sue")
    for m in MODALITIES:
        _ready(page, "sue", m)
    show_when_ready(page, "sue")
    assert set(page.suggest.labels) and all(w.endswith("possible") for w in page.suggest.labels)
    for _ in range(4):  # evidence: the user always picks a "beep" (item i % 10 == 2)
        page.quick._ask()
        beeps = [j for j, r in enumerate(page.session.quick.refs) if r.id % 10 == 2]
        page.quick._answer(beeps[0] if beeps else None)
    assert len(page.suggest.triples) >= 1
    words = [label.rsplit(" — ", 1)[-1] for label in page.suggest.labels]
    assert len(words) == 5 and set(words) <= {"strong match", "good match", "possible"}
    assert words[0] != "possible"  # the best of 150 is above 95 % of them
    assert all(set(t) == set(MODALITIES) for t in page.suggest.triples)
    page.suggest._use(list(page.suggest.triples[0].values()))
    finals = store.final_signals("sue")[page.session.signal]
    assert finals == page.suggest.triples[0]
    assert page.session.player.plays[-1]["fill"] is True  # the whole signal plays
