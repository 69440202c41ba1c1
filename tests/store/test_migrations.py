"""A database made by each earlier store schema version opens, migrates and keeps its data."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.store import SCHEMA_VERSION, Store

FIXTURES = Path(__file__).parent / "fixtures"


def test_v1_fixture_opens_with_everything(tmp_path: Path) -> None:
    db = tmp_path / "kuri.sqlite3"
    shutil.copy(FIXTURES / "store_v1.sqlite3", db)
    store = Store.open(tmp_path)
    assert store.previous_version == 1
    assert [u.name for u in store.list_users()] == ["ada", "bo"]
    (search_set, query_set) = store.presented_sets(user="ada")
    assert [str(r) for r in search_set.explored] == ["kinetic:10", "kinetic:20"]
    assert [str(r) for r in search_set.ignored] == ["kinetic:5", "kinetic:15"]
    assert query_set.context == "query"
    answers = store.query_answers(user="ada")
    assert [a.choice for a in answers] == [BehaviorRef.parse("visual:2"), None]
    (ranking,) = store.rankings(user="bo")
    assert str(ranking.worst_to_best[1]) == "study/auditory:7"
    assert ranking.conditions[2] is None
    assert store.final_signals("ada") == {
        Signal.IDLE: {Modality.KINETIC: BehaviorRef.parse("kinetic:20"), Modality.AUDITORY: None}
    }
    assert store.ui_state("ada") == {"signal": "idle", "modality": "kinetic"}
    store.close()
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert conn.execute("SELECT MAX(version) FROM schema_version").fetchone()[0] == SCHEMA_VERSION
    conn.close()


def test_fresh_database_starts_at_zero(tmp_path: Path) -> None:
    store = Store.open(tmp_path)
    assert store.previous_version == 0
    store.close()


def test_v2_fixture_opens_with_its_file_records(tmp_path: Path) -> None:
    shutil.copy(FIXTURES / "store_v2.sqlite3", tmp_path / "kuri.sqlite3")
    with Store.open(tmp_path) as store:
        assert store.previous_version == 2
        assert [u.name for u in store.list_users()] == ["ada", "bo"]
        assert store.user_file_paths("ada") == ["exports/kuri-signals-ada-20260101-000000.zip"]
        assert store.user_file_paths("bo") == []
        assert store.final_signals("ada")[Signal.IDLE][Modality.KINETIC] == BehaviorRef.parse(
            "kinetic:20"
        )


def test_v1_fixture_gains_an_empty_user_files_table(tmp_path: Path) -> None:
    shutil.copy(FIXTURES / "store_v1.sqlite3", tmp_path / "kuri.sqlite3")
    with Store.open(tmp_path) as store:
        assert store.user_file_paths("ada") == []
        store.record_file("ada", "exports/x.zip", kind="export")
        assert store.user_file_paths("ada") == ["exports/x.zip"]
