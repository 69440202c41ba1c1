"""study export (CSVs) and study merge (several data directories, users renamed on conflict)."""

from __future__ import annotations

import csv
import shutil
import sqlite3
from pathlib import Path

import pytest

from kuri_customizer.cli import main
from kuri_customizer.errors import KuriError, NotFoundError
from kuri_customizer.export.userdata import study_export, study_merge
from kuri_customizer.store import Store

FIXTURE_V1 = Path(__file__).resolve().parents[1] / "store" / "fixtures" / "store_v1.sqlite3"


def _session(root: Path, user: str, offset: int = 0) -> None:
    with Store.open(root) as store:
        sid = store.start_session(user)
        search = store.log_search(user, "idle", "kinetic", "nod", ["slow"], session=sid)
        refs = [f"kinetic:{i + offset}" for i in range(5)]
        pid = store.log_presented(
            user, "idle", "kinetic", refs, context="search", search_id=search, session=sid
        )
        store.log_try(user, pid, refs[3])
        store.log_try(user, pid, refs[1])
        q = ["visual:1", "visual:2", "visual:3"]
        qp = store.log_presented(user, "idle", "visual", q, context="query", session=sid)
        store.log_query_answer(user, "idle", "visual", q, None, presented_id=qp, session=sid)
        store.log_ranking(
            user,
            "idle",
            "auditory",
            [f"auditory:{i}" for i in range(5)],
            trial=2,
            conditions=["a", "b", None, "d", "e"],
            session=sid,
        )
        store.finalize(user, "idle", "kinetic", refs[1], session=sid)
        store.finalize(user, "idle", "visual", None, session=sid)
        store.set_ui_state(user, {"at": offset})


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_study_export_csvs(tmp_path: Path) -> None:
    home = tmp_path / "home"
    _session(home, "ann")
    _session(home, "bob", offset=10)
    out = tmp_path / "csv"
    counts = study_export(home, out)
    assert counts["presented_sets.csv"] == 4 and counts["rankings.csv"] == 10
    sets = _read(out / "presented_sets.csv")
    first = sets[0]
    assert first["user"] == "ann" and first["context"] == "search"
    assert first["explored"] == "kinetic:3;kinetic:1"
    assert first["ignored"] == "kinetic:0;kinetic:2;kinetic:4"
    assert _read(out / "queries.csv")[0]["choice"] == ""
    ranks = _read(out / "rankings.csv")
    assert [r["ref"] for r in ranks[:5]] == [f"auditory:{i}" for i in range(5)]
    assert ranks[2]["condition"] == "" and ranks[4]["rank"] == "4"
    finals = _read(out / "final_signals.csv")
    assert finals[0]["kinetic"] == "kinetic:1" and finals[0]["visual"] == "none"
    assert finals[0]["auditory"] == ""
    assert len(_read(out / "tries.csv")) == 4
    only = study_export(home, tmp_path / "ann", user="ann")
    assert only["presented_sets.csv"] == 2 and only["users.csv"] == 1
    with pytest.raises(NotFoundError):
        study_export(home, tmp_path / "x", user="ghost")


def test_study_merge_renames_and_keeps_everything(tmp_path: Path, capsys) -> None:
    p1, p2, p3 = tmp_path / "p1", tmp_path / "p2", tmp_path / "p3"
    _session(p1, "ann")
    _session(p2, "ann", offset=10)
    _session(p2, "cy", offset=20)
    p3.mkdir()
    shutil.copy(FIXTURE_V1, p3 / "kuri.sqlite3")  # an older-schema participant
    before = (p3 / "kuri.sqlite3").read_bytes()
    out = tmp_path / "merged"
    report = study_merge([p1, p2, p3], out)
    assert [(r["user"], r["as"], r["renamed"]) for r in report] == [
        ("ann", "ann", False),
        ("ann", "ann-p2", True),
        ("cy", "cy", False),
        ("ada", "ada", False),
        ("bo", "bo", False),
    ]
    assert (p3 / "kuri.sqlite3").read_bytes() == before  # sources are only read
    with Store.open(out) as merged, Store.open(p2) as src:
        assert (
            merged.presented_sets(user="ann-p2")[0].explored
            == src.presented_sets(user="ann")[0].explored
        )
        a, b = merged.presented_sets(user="ann-p2"), src.presented_sets(user="ann")
        assert [(s.shown, s.explored, s.time, s.context) for s in a] == [
            (s.shown, s.explored, s.time, s.context) for s in b
        ]
        assert merged.final_signals("ann-p2") == src.final_signals("ann")
        assert merged.query_answers(user="ann-p2")[0].presented_id == a[1].id
        assert merged.rankings(user="cy")[0].conditions == src.rankings(user="cy")[0].conditions
        assert merged.ui_state("ann-p2") == {"at": 10}
        assert merged.final_signals("ada")
    conn = sqlite3.connect(out / "kuri.sqlite3")
    assert conn.execute("PRAGMA foreign_key_check").fetchall() == []
    conn.close()
    # Through the CLI, merging again renames once more.
    capsys.readouterr()
    assert main(["study", "merge", str(p1), "--out", str(out)]) == 0
    assert "ann -> ann-p1 (renamed" in capsys.readouterr().out


def test_study_merge_errors(tmp_path: Path) -> None:
    with pytest.raises(NotFoundError, match="not a data directory"):
        study_merge([tmp_path / "empty"], tmp_path / "out")
    _session(tmp_path / "p", "u")
    with pytest.raises(KuriError, match="target cannot also be a source"):
        study_merge([tmp_path / "p"], tmp_path / "p")
