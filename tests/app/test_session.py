"""The per-page controller: every event is in the store when the call returns."""

from __future__ import annotations

import io
import json
import zipfile
from typing import TYPE_CHECKING, cast

import numpy as np
import pytest

from kuri_customizer.app.session import ClientSession
from kuri_customizer.errors import KuriError
from kuri_customizer.names import BehaviorRef, Modality, Signal

if TYPE_CHECKING:
    from tests.app.conftest import SyncPlayer


def plays(session: ClientSession) -> list[dict]:
    """What the session's synchronous test player was asked to play."""
    return cast("SyncPlayer", session.player).plays


def make_session(services, name: str = "alice") -> ClientSession:
    session = ClientSession(services, client="test")
    session.player = services.make_player([])
    session.select_user(name)
    return session


def test_search_logs_the_presented_list_and_tries_split_it(fake_services):
    s = make_session(fake_services)
    shown = s.search(Modality.VISUAL, "heart")
    assert 0 < len(shown.behaviors) <= 100
    a, b = shown.refs[1], shown.refs[4]
    s.try_option(a)
    s.try_option(b)
    s.try_option(a)
    (row,) = fake_services.store.presented_sets(user="alice")
    assert list(row.shown) == shown.refs
    assert list(row.explored) == [a, b]
    assert set(row.ignored) == set(shown.refs) - {a, b}
    assert set(row.explored).isdisjoint(row.ignored)
    assert len(row.tries) == 3
    assert s.candidates[Signal.IDLE][Modality.VISUAL] == a
    assert len(plays(s)) == 3


def test_a_list_of_a_hundred_is_shown_a_page_at_a_time_and_each_view_is_logged(fake_services):
    """A list holds up to 100 options; the page shows GALLERY_PAGE of them, and each "Show
    more" a page more: every view is a presented set of exactly what it shows (what was never
    shown is not "ignored"), and a try attaches to the view it was clicked in."""
    from kuri_customizer.app.session import GALLERY_PAGE

    s = make_session(fake_services)
    listed = s.search(Modality.KINETIC, "")
    assert len(listed.behaviors) == 100 and len(listed.shown) == GALLERY_PAGE
    (row,) = fake_services.store.presented_sets(user="alice", modality=Modality.KINETIC)
    assert list(row.shown) == listed.refs[:GALLERY_PAGE] and not row.explored
    beyond = listed.refs[GALLERY_PAGE]
    with pytest.raises(KuriError, match="not among"):
        s.try_option(beyond)  # listed but not shown yet
    s.try_option(listed.refs[0])
    more = s.show_more(Modality.KINETIC)
    assert len(more.shown) == 2 * GALLERY_PAGE
    first, second = fake_services.store.presented_sets(user="alice", modality=Modality.KINETIC)
    assert list(second.shown) == listed.refs[: 2 * GALLERY_PAGE]
    assert second.search_id == first.search_id is not None
    s.try_option(beyond)
    first, second = fake_services.store.presented_sets(user="alice", modality=Modality.KINETIC)
    assert list(first.explored) == [listed.refs[0]] and list(second.explored) == [beyond]
    while len(s.results[Modality.KINETIC].shown) < 100:
        s.show_more(Modality.KINETIC)
    n = len(fake_services.store.presented_sets(user="alice"))
    assert s.show_more(Modality.KINETIC).shown == listed.behaviors  # all shown: no new view
    assert len(fake_services.store.presented_sets(user="alice")) == n


def test_trying_an_option_that_was_not_shown_is_refused(fake_services):
    s = make_session(fake_services)
    s.search(Modality.VISUAL, "heart")
    with pytest.raises(KuriError, match="not among"):
        s.try_option(BehaviorRef.builtin("visual", 1))  # "star 1": not in the heart list


def test_quick_choice_and_none_of_these_are_logged(fake_services):
    s = make_session(fake_services)
    s.search(Modality.AUDITORY, "")
    q = s.new_quick_choice(Modality.AUDITORY)
    assert len(q.refs) == 3 and len(set(q.refs)) == 3
    s.try_option(q.refs[0], context="query")
    chosen = s.answer_quick_choice(2)
    assert chosen == q.refs[2]
    q2 = s.new_quick_choice(Modality.AUDITORY)
    assert s.answer_quick_choice(None) is None
    answers = fake_services.store.query_answers(user="alice")
    assert [a.choice for a in answers] == [q.refs[2], None]
    assert list(answers[1].options) == q2.refs
    sets = fake_services.store.presented_sets(user="alice", modality=Modality.AUDITORY)
    query_sets = [p for p in sets if p.context == "query"]
    assert list(query_sets[0].explored) == [q.refs[0]]
    with pytest.raises(KuriError, match="ask for three"):
        s.answer_quick_choice(0)


def test_ranking_needs_all_five_and_is_saved_worst_first(fake_services):
    s = make_session(fake_services)
    s.search(Modality.KINETIC, "nod")
    state = s.new_ranking(Modality.KINETIC)
    refs = state.options.refs
    assert len(refs) == 5
    for r in reversed(refs[1:]):
        s.rank_pick(r)
    with pytest.raises(KuriError, match="all 5"):
        s.submit_ranking()
    s.rank_pick(refs[0])
    order = s.submit_ranking()
    (ranking,) = fake_services.store.rankings(user="alice")
    assert list(ranking.worst_to_best) == order == [*reversed(refs[1:]), refs[0]]


def test_finalize_and_resume_in_a_new_session(fake_services):
    s = make_session(fake_services)
    s.select_signal("has_item")
    s.search(Modality.VISUAL, "star", ("star",))
    ref = s.results[Modality.VISUAL].refs[0]
    s.try_option(ref)
    s.finalize(Modality.VISUAL, ref)
    s.finalize(Modality.AUDITORY, None)
    s.select_modality(Modality.KINETIC)
    finals = fake_services.final_signals("alice")
    assert finals[Signal.HAS_ITEM] == {Modality.VISUAL: ref, Modality.AUDITORY: None}
    s.close()

    again = make_session(fake_services)  # a restarted page of the same user
    assert again.signal == Signal.HAS_ITEM
    assert again.modality == Modality.KINETIC
    assert again.queries[Modality.VISUAL] == ("star", ("star",))
    assert again.candidates[Signal.HAS_ITEM][Modality.VISUAL] == ref
    assert again.whole_signal() == [ref]
    json.dumps(again.ui_state())  # what is stored is plain JSON


def test_new_user_starts_on_first_unfinished_signal(fake_services):
    store = fake_services.store
    store.user("bob", create=True)
    for m in Modality:
        store.finalize("bob", "idle", m, None)
    s = make_session(fake_services, "bob")
    assert s.signal == Signal.SEARCHING


def test_play_whole_signal_plays_each_modality_once(fake_services):
    s = make_session(fake_services)
    with pytest.raises(KuriError, match="nothing chosen"):
        s.play_whole_signal()
    for m in Modality:
        shown = s.search(m, "")
        s.try_option(shown.refs[0])
    refs = s.play_whole_signal()
    assert sorted(r.modality.value for r in refs) == ["auditory", "kinetic", "visual"]
    last = plays(s)[-1]
    assert all(last[m.value] is not None for m in Modality)


def test_a_try_loops_and_keeps_the_chosen_visual_on_the_screen(fake_services):
    s = make_session(fake_services)
    sound = s.search(Modality.AUDITORY, "").refs[0]
    s.try_option(sound)  # nothing on the screen chosen yet: the sound alone
    first = plays(s)[-1]
    assert first["visual"] is None and first["auditory"] is not None
    assert first["loop"] and first["at_least_s"] >= 3.0 and not first["fill"]
    visual = s.search(Modality.VISUAL, "").refs[0]
    s.try_option(visual)
    s.try_option(sound)
    s.try_option(s.search(Modality.KINETIC, "").refs[0])
    for play in plays(s)[-2:]:
        assert play["visual"] is not None and play["loop"]
    assert s.candidates[Signal.IDLE][Modality.VISUAL] == visual
    s.play_whole_signal()
    assert plays(s)[-1]["fill"] and plays(s)[-1]["loop"]


def test_export_writes_a_bundle_of_the_choices(fake_services):
    s = make_session(fake_services)
    s.finalize(Modality.KINETIC, "kinetic:3")
    name, content, path = s.export()
    assert path.is_file() and name.endswith(".zip") and path.read_bytes() == content
    with zipfile.ZipFile(io.BytesIO(content)) as z:
        signals = json.loads(z.read(next(n for n in z.namelist() if n.endswith("signals.json"))))
    assert signals["signals"]["idle"]["kinetic"]["ref"] == "kinetic:3"


def test_user_name_is_required(fake_services):
    s = ClientSession(fake_services)
    with pytest.raises(KuriError, match="user"):
        s.select_user("  ")
    with pytest.raises(KuriError, match="Who"):
        s.search(Modality.VISUAL, "")


def test_launch_user_skips_a_finished_remembered_signal(fake_services):
    s = make_session(fake_services, "gil")
    s.select_signal("searching")
    for m in Modality:
        s.finalize(m, None)
    s.close()
    resumed = ClientSession(fake_services)
    resumed.select_user("gil")
    assert resumed.signal == Signal.SEARCHING  # where the user was
    launched = ClientSession(fake_services)
    launched.select_user("gil", unfinished=True)
    assert launched.signal == Signal.IDLE  # --user: the first unfinished signal


def test_the_screen_camera_faces_the_screen_from_the_default_side():
    from kuri_customizer.app.scene import CAMERA_POSITION, SCREEN_VIEW_M, screen_camera

    centre = np.array([0.1, 0.0, 0.3])
    tilted = np.array([np.cos(0.3), 0.0, np.sin(0.3), 0.0])  # rotated about +y
    position, look_at = screen_camera(centre, tilted)
    assert np.allclose(look_at, centre)
    offset = np.asarray(position) - centre
    assert np.linalg.norm(offset) == pytest.approx(SCREEN_VIEW_M)
    assert np.dot(offset, np.asarray(CAMERA_POSITION) - centre) > 0
    flipped, _ = screen_camera(centre, np.array([0.0, 1.0, 0.0, 0.0]))  # normal −z → +z side
    assert np.dot(np.asarray(flipped) - centre, np.asarray(CAMERA_POSITION) - centre) > 0
