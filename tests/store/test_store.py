"""The Store API: every event round-trips, bad input is a one-line KuriError, writes are durable."""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

import pytest

from kuri_customizer.errors import KuriError, NotFoundError, ValidationError
from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.store import SCHEMA_VERSION, Store


@pytest.fixture
def store(tmp_path: Path):
    s = Store.open(tmp_path)
    yield s
    s.close()


def test_users_create_list_and_missing(store: Store) -> None:
    a = store.user("alice")
    assert store.user("alice") == a
    store.user("bob")
    assert [u.name for u in store.list_users()] == ["alice", "bob"]
    with pytest.raises(NotFoundError, match="carol"):
        store.user("carol", create=False)
    with pytest.raises(ValidationError, match="user"):
        store.user("   ")
    with pytest.raises(ValidationError):
        store.user("x" * 65)


def test_presented_set_split_explored_ignored(store: Store) -> None:
    refs = [f"kinetic:{i}" for i in (9, 3, 7, 1)]
    pid = store.log_presented("alice", "has-item", "kinetic", refs, context="search")
    store.log_try("alice", pid, "kinetic:7")
    store.log_try("alice", pid, BehaviorRef.builtin("kinetic", 9))
    store.log_try("alice", pid, "kinetic:7")
    (ps,) = store.presented_sets(user="alice")
    assert ps.id == pid and ps.signal is Signal.HAS_ITEM and ps.modality is Modality.KINETIC
    assert [str(r) for r in ps.shown] == refs
    assert [str(r) for r in ps.explored] == ["kinetic:7", "kinetic:9"]
    assert [str(r) for r in ps.ignored] == ["kinetic:3", "kinetic:1"]
    assert len(ps.tries) == 3 and ps.tries[0][1] <= ps.tries[-1][1]
    assert store.presented_sets(signal="idle") == []
    assert store.presented_sets(modality="kinetic", context="search")[0].id == pid


def test_collection_refs_round_trip(store: Store) -> None:
    pid = store.log_presented(
        "u", "idle", "auditory", ["study/auditory:536", "auditory:1"], context="suggestions"
    )
    store.log_try("u", pid, "study/auditory:536")
    (ps,) = store.presented_sets()
    assert ps.explored == (BehaviorRef("study", Modality.AUDITORY, 536),)


def test_bad_refs_and_signals_are_clear(store: Store) -> None:
    with pytest.raises(ValidationError, match="signal"):
        store.log_presented("u", "dancing", "visual", ["visual:1"], context="search")
    with pytest.raises(ValidationError, match=r"refs\[1\].*kinetic behavior; expected visual"):
        store.log_presented("u", "idle", "visual", ["visual:1", "kinetic:2"], context="search")
    with pytest.raises(ValidationError, match=r"refs\[0\]"):
        store.log_presented("u", "idle", "visual", ["nonsense"], context="search")
    with pytest.raises(ValidationError, match="context"):
        store.log_presented("u", "idle", "visual", ["visual:1"], context="browse")
    with pytest.raises(ValidationError, match="twice"):
        store.log_presented("u", "idle", "visual", ["visual:1", "visual:1"], context="search")
    pid = store.log_presented("u", "idle", "visual", ["visual:1"], context="search")
    with pytest.raises(ValidationError, match="not shown"):
        store.log_try("u", pid, "visual:2")
    with pytest.raises(NotFoundError, match="presented set"):
        store.log_try("u", pid + 100, "visual:1")
    with pytest.raises(NotFoundError):
        store.log_try("other", pid, "visual:1")  # someone else's set
    with pytest.raises(ValidationError, match="choice"):
        store.log_query_answer("u", "idle", "visual", ["visual:1", "visual:2"], "visual:3")
    with pytest.raises(ValidationError, match="conditions"):
        store.log_ranking("u", "idle", "visual", ["visual:1", "visual:2"], conditions=["a"])
    with pytest.raises(ValidationError, match="idle.kinetic"):
        store.finalize("u", "idle", "kinetic", "visual:3")
    # Nothing half-written by the failures.
    assert store.counts()["presented_sets"] == 1
    assert store.counts()["tries"] == 0


def test_query_answers_and_rankings(store: Store) -> None:
    opts = ["visual:4", "visual:5", "visual:6"]
    pid = store.log_presented("u", "idle", "visual", opts, context="query")
    store.log_query_answer("u", "idle", "visual", opts, "visual:5", presented_id=pid)
    store.log_query_answer("u", "idle", "visual", opts, None)
    a, b = store.query_answers(user="u")
    assert a.choice == BehaviorRef.parse("visual:5") and a.presented_id == pid
    assert b.choice is None and [str(r) for r in b.options] == opts
    items = ["kinetic:1", "kinetic:2", "kinetic:3", "kinetic:4", "kinetic:5"]
    store.log_ranking(
        "u", "searching", "kinetic", items, trial=4, conditions=["x", None] * 2 + ["y"]
    )
    (r,) = store.rankings(signal="searching")
    assert [str(x) for x in r.worst_to_best] == items and r.trial == 4
    assert r.conditions == ("x", None, "x", None, "y")


def test_finalize_history_and_current(store: Store) -> None:
    store.finalize("u", "idle", "kinetic", "kinetic:1")
    store.finalize("u", "idle", "kinetic", "kinetic:2")
    store.finalize("u", "idle", "visual", None)
    store.finalize("u", "has_information", "auditory", "auditory:3")
    final = store.final_signals("u")
    assert final == {
        Signal.IDLE: {Modality.KINETIC: BehaviorRef.parse("kinetic:2"), Modality.VISUAL: None},
        Signal.HAS_INFO: {Modality.AUDITORY: BehaviorRef.parse("auditory:3")},
    }
    assert len(store.finalizations(user="u", signal="idle")) == 3
    ids = store.finalize_many("u", {Signal.IDLE: {Modality.KINETIC: None}})
    assert len(ids) == 1 and store.final_signals("u")[Signal.IDLE][Modality.KINETIC] is None


def test_ui_state_and_events(store: Store) -> None:
    assert store.ui_state("u") == {}
    store.set_ui_state("u", {"signal": "idle", "n": [1, 2]})
    store.set_ui_state("u", {"signal": "searching"})
    assert store.ui_state("u") == {"signal": "searching"}
    with pytest.raises(ValidationError, match="ui_state"):
        store.set_ui_state("u", {"x": object()})
    store.log_search("u", "idle", "visual", "heart", ["red"])
    pid = store.log_presented("u", "idle", "visual", ["visual:1", "visual:2"], context="search")
    store.log_try("u", pid, "visual:2")
    store.finalize("u", "idle", "visual", "visual:2")
    kinds = [e.kind for e in store.events(user="u")]
    assert kinds == ["search", "presented", "try", "finalize"]
    ev = store.events(user="u")
    assert ev[0].data == {"query": "heart", "tags": ["red"]}
    assert ev[2].data["ref"] == "visual:2" and ev[2].signal is Signal.IDLE


def test_delete_user_removes_every_row(store: Store) -> None:
    pid = store.log_presented("a", "idle", "visual", ["visual:1", "visual:2"], context="search")
    store.log_try("a", pid, "visual:1")
    store.log_ranking("a", "idle", "visual", ["visual:1", "visual:2"])
    store.finalize("a", "idle", "visual", "visual:1")
    store.set_ui_state("a", {"k": 1})
    store.start_session("a")
    store.finalize("b", "idle", "visual", "visual:9")
    removed = store.delete_user("a")
    assert removed["tries"] == 1 and removed["presented_sets"] == 1
    conn = sqlite3.connect(store.path)
    for table in ("presented_items", "ranking_items", "tries", "ui_state", "sessions"):
        assert conn.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0] == 0, table
    assert conn.execute("SELECT COUNT(*) FROM finalizations").fetchone()[0] == 1
    conn.close()
    assert [u.name for u in store.list_users()] == ["b"]
    with pytest.raises(NotFoundError):
        store.delete_user("a")


def test_rename_user(store: Store) -> None:
    store.finalize("a", "idle", "visual", "visual:1")
    store.user("b")
    with pytest.raises(ValidationError, match="taken"):
        store.rename_user("a", "b")
    store.rename_user("a", "a2")
    assert Signal.IDLE in store.final_signals("a2")


def test_committed_before_return_visible_to_other_connection(tmp_path: Path) -> None:
    store = Store.open(tmp_path)
    store.finalize("u", "idle", "visual", "visual:1")
    # A second, independent connection sees it at once (no pending transaction).
    conn = sqlite3.connect(tmp_path / "kuri.sqlite3")
    assert conn.execute("SELECT ref FROM finalizations").fetchall() == [("visual:1",)]
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()
    store.close()
    with pytest.raises(KuriError, match="closed"):
        store.user("u")


def test_threads_write_concurrently(tmp_path: Path) -> None:
    store = Store.open(tmp_path)
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(25):
                pid = store.log_presented(
                    f"user{k}", "idle", "kinetic", [f"kinetic:{i}", "kinetic:999"], context="search"
                )
                store.log_try(f"user{k}", pid, f"kinetic:{i}")
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    sets = store.presented_sets()
    assert len(sets) == 100 and all(len(s.explored) == 1 for s in sets)
    store.close()


def test_schema_version_recorded_and_newer_refused(tmp_path: Path) -> None:
    Store.open(tmp_path).close()
    conn = sqlite3.connect(tmp_path / "kuri.sqlite3")
    assert conn.execute("SELECT MAX(version) FROM schema_version").fetchone()[0] == SCHEMA_VERSION
    conn.execute("INSERT INTO schema_version VALUES (?, 0, 'future')", (SCHEMA_VERSION + 1,))
    conn.commit()
    conn.close()
    with pytest.raises(KuriError, match="newer"):
        Store.open(tmp_path)


def test_not_a_database_is_clear(tmp_path: Path) -> None:
    (tmp_path / "kuri.sqlite3").write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(KuriError, match="kuri.sqlite3"):
        Store.open(tmp_path)


def test_leaves_library_tables_alone(tmp_path: Path) -> None:
    conn = sqlite3.connect(tmp_path / "kuri.sqlite3")
    conn.execute("CREATE TABLE lib_behaviors (ref TEXT PRIMARY KEY)")
    conn.execute("INSERT INTO lib_behaviors VALUES ('kinetic:1')")
    conn.commit()
    conn.close()
    Store.open(tmp_path).close()
    conn = sqlite3.connect(tmp_path / "kuri.sqlite3")
    assert conn.execute("SELECT ref FROM lib_behaviors").fetchall() == [("kinetic:1",)]
    conn.close()


def test_reads_of_an_unknown_user_are_empty(store: Store) -> None:
    store.finalize("a", "idle", "visual", "visual:1")
    assert store.presented_sets(user="nobody") == []
    assert store.final_signals("nobody") == {}
    assert store.rankings(user="nobody") == [] and store.events(user="nobody") == []
    assert [u.name for u in store.list_users()] == ["a"]  # reading created no one
