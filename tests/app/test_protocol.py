"""``launch --protocol ranking`` on the server side: 10 trials, conditions, super trials, resume."""

from __future__ import annotations

import numpy as np
import pytest

from kuri_customizer.app.protocol import RankingProtocol
from kuri_customizer.app.session import ClientSession
from kuri_customizer.app.study_protocol import ranking_candidates
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.names import BehaviorRef, Modality, Signal


def _protocol(services) -> RankingProtocol:
    lib = services.library
    ex = [BehaviorRef.builtin(Modality.KINETIC, i) for i in (0, 3)]
    cands = ranking_candidates(lib, ex, Modality.KINETIC, rng=np.random.default_rng(1), k=40)
    return RankingProtocol(_signal(), Modality.KINETIC, cands)


def _signal() -> Signal:
    from kuri_customizer.names import SIGNALS

    return SIGNALS[1]


def _rank_once(session: ClientSession) -> list[BehaviorRef]:
    state = session.new_ranking()
    # rank by id: smallest id = worst
    for ref in sorted(state.options.refs, key=lambda r: r.id):
        session.rank_pick(ref)
    return session.submit_ranking()


def test_ten_trials_logged_with_conditions_supers_and_resume(fake_services):
    proto = _protocol(fake_services)
    session = ClientSession(fake_services)
    session.protocol = proto
    session.select_user("participant 1")
    answers = []
    for t in range(5):
        assert session.protocol_trial() == t
        answers.append(_rank_once(session))
    # restart: a new page / server with a fresh protocol object resumes at trial 5
    session.close()
    again = ClientSession(fake_services)
    again.protocol = _protocol(fake_services)
    again.select_user("participant 1")
    assert again.protocol_trial() == 5
    for _ in range(5, 10):
        answers.append(_rank_once(again))
    assert again.protocol_trial() is None
    with pytest.raises(ValidationError, match="complete"):
        again.new_ranking()

    rows = fake_services.store.rankings(user="participant 1")
    assert [r.trial for r in rows] == list(range(10))
    assert all(r.modality is Modality.KINETIC and r.signal is _signal() for r in rows)
    for r in rows:
        assert len(r.conditions) == 5
        assert set(r.conditions) <= {"random", "tags"}
    # regular trials: no item repeats across trials
    regular = [ref for r in rows if r.trial not in (4, 9) for ref in r.worst_to_best]
    assert len(regular) == len(set(regular)) == 40
    winners = [rows[t].worst_to_best[-1] for t in range(10)]
    assert set(winners[:4]) | {rows[3].worst_to_best[-2]} == set(rows[4].worst_to_best)
    assert set(winners[5:9]) | {winners[4]} == set(rows[9].worst_to_best)
    # a super item keeps the condition it had when first ranked
    first = {ref: c for r in rows[:4] for ref, c in zip(r.worst_to_best, r.conditions, strict=True)}
    assert all(
        first[ref] == c for ref, c in zip(rows[4].worst_to_best, rows[4].conditions, strict=True)
    )


def test_same_plan_after_restart(fake_services):
    a, b = _protocol(fake_services), _protocol(fake_services)
    assert a.plan("x") == b.plan("x")
    assert a.plan("x") != a.plan("y")


def test_no_protocol_keeps_free_ranking(fake_services):
    session = ClientSession(fake_services)
    session.select_user("free")
    order = _rank_once(session)
    rows = fake_services.store.rankings(user="free")
    assert rows[0].trial is None and list(rows[0].worst_to_best) == order


def test_launch_protocol_options_are_checked(tmp_path, capsys):
    from kuri_customizer.cli import main

    base = ["launch", "--no-open-browser", "--data-dir", str(tmp_path)]
    assert main([*base, "--protocol", "survey"]) == 2
    assert capsys.readouterr().err.strip().startswith("error: --protocol: unknown")
    assert main([*base, "--protocol", "ranking", "--modality", "kinetic"]) == 2
    assert "--study" in capsys.readouterr().err
    assert main([*base, "--signal", "idle"]) == 2
    assert "only with --protocol" in capsys.readouterr().err
    missing = ["--modality", "kinetic", "--signal", "idle", "--study", str(tmp_path / "none")]
    assert main([*base, "--protocol", "ranking", *missing]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err


def test_from_study_visual_without_study_collection_is_clear(fake_services, study_dir):
    proto = RankingProtocol.from_study(
        lambda: fake_services.library, study_dir, signal=_signal(), modality="visual"
    )
    with pytest.raises(KuriError, match="collection 'study'"):
        proto.plan("anyone")


def test_rank_panel_runs_the_protocol_to_completion(fake_services):
    from kuri_customizer.app.server import AppServer

    from .test_server import connect_page  # the headless client connected to a page

    server = AppServer(
        fake_services.data_dir, port=0, services=fake_services, protocol=_protocol(fake_services)
    ).start()
    try:
        c, page = connect_page(server)
        page.open_user("pat")
        assert page.session.signal == _signal()
        assert "trial 1 of 10" in page.rank.trial_md.content
        for t in range(10):
            page.rank._start()
            refs = page.session.rank.options.refs
            for ref in refs:
                page.rank._pick(ref)
            assert not page.rank.save.disabled
            page.rank._save()
            if t < 9:
                assert f"trial {t + 2} of 10" in page.rank.trial_md.content
        assert "session is complete" in page.rank.trial_md.content
        assert page.rank.start.disabled
        assert [r.trial for r in fake_services.store.rankings(user="pat")] == list(range(10))
        c.close()
    finally:
        server.stop()
