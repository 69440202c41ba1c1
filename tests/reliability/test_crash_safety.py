"""Nothing acknowledged is lost: a scripted session SIGKILLed at seeded random moments (a reduced
count here; benchmarks/bench_reliability.py runs the full one)."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from kuri_customizer.store import Store
from tests.harness.crashtest import run_kill_harness, verify


@pytest.mark.slow
def test_sigkill_loses_nothing_acknowledged(tmp_path: Path) -> None:
    report = run_kill_harness(tmp_path / "w", kills=20, seed=20261213, max_delay_s=0.25)
    assert report.problems == []
    assert report.kills == 20
    assert report.integrity_failures == 0
    assert report.lost == 0
    assert report.acknowledged > 100  # the kills landed mid-session, not before it
    assert report.events_in_db >= report.acknowledged * 0.5


def test_verify_detects_a_lost_or_altered_event(tmp_path: Path) -> None:
    db = tmp_path / "kuri.sqlite3"
    with Store(db) as store:
        fid = store.finalize("u", "idle", "kinetic", "kinetic:3")
        pid = store.log_presented(
            "u", "idle", "kinetic", ["kinetic:1", "kinetic:2"], context="search"
        )
    good = [
        {"k": "finalize", "id": fid, "v": "kinetic:3"},
        {"k": "presented", "id": pid, "v": [2, "kinetic:1"]},
    ]
    assert verify(db, good, []) == (0, True, [])
    lost, ok, problems = verify(db, good + [{"k": "finalize", "id": fid + 1, "v": "kinetic:4"}], [])
    assert lost == 1 and ok and "finalize" in problems[0]
    lost, _, _ = verify(db, [{"k": "finalize", "id": fid, "v": "kinetic:9"}], [])
    assert lost == 1
    with Store(db) as store:
        store.set_ui_state("u", {"step": 4, "seed": 1})  # older than what was acknowledged
    lost, _, problems = verify(db, [{"k": "ui_state", "id": 0, "v": ["u", 5, 1]}], [1, 2])
    assert lost == 1 and "ui_state" in problems[0]


def test_verify_detects_corruption(tmp_path: Path) -> None:
    db = tmp_path / "kuri.sqlite3"
    with Store(db) as store:
        for i in range(200):
            store.log_search("u", "idle", "visual", "x" * 200 + str(i))
    conn = sqlite3.connect(db)
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    conn.close()
    data = bytearray(db.read_bytes())
    for offset in range(4096 * 2, len(data), 4096):
        data[offset + 100 : offset + 160] = b"\xff" * 60  # smash every page past the schema
    db.write_bytes(bytes(data))
    lost, ok, problems = verify(db, [], [])
    assert not ok and problems
    json.dumps(problems)  # the report is plain data
