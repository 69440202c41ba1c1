"""Database faults end in one clear line and never in writes to a bad file (issue 15):
a writer holding the lock, a damaged file (and ``doctor`` salvaging it), a zero-length file in
a data directory used before."""

from __future__ import annotations

import hashlib
import json
import os
import random
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from kuri_customizer import dbhealth
from kuri_customizer.errors import KuriError
from kuri_customizer.library import db as libdb
from kuri_customizer.store import Store

EXE = Path(sys.executable).with_name("kuri-customizer")


def cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [str(EXE), *args], capture_output=True, text=True, timeout=timeout, env=env
    )


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode != 0, proc.stdout
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _populated(root: Path) -> dict:
    """Users and events first (the first pages), then a large imported collection."""
    with Store.open(root) as store:
        for u in ("ann", "bob"):
            pid = store.log_presented(
                u, "idle", "kinetic", ["kinetic:1", "kinetic:2"], context="search"
            )
            store.log_try(u, pid, "kinetic:2")
            store.log_ranking(u, "idle", "kinetic", ["kinetic:1", "kinetic:2"])
            store.finalize(u, "idle", "kinetic", "kinetic:2")
            store.set_ui_state(u, {"signal": "idle"})
        expected = {
            "users": [x.name for x in store.list_users()],
            "finals": {u: str(store.final_signals(u)) for u in ("ann", "bob")},
            "tries": {u: store.counts(u)["tries"] for u in ("ann", "bob")},
        }
    conn = libdb.connect(root / "kuri.sqlite3")
    conn.execute("BEGIN IMMEDIATE")
    rng = random.Random(0)
    for i in range(4000):
        words = " ".join(rng.choice(["bell", "chime", "soft", "loud", "beep"]) for _ in range(30))
        conn.execute(
            "INSERT INTO lib_behaviors (collection, coll_order, modality, id, name, tags,"
            " description, source, recipe, duration_s, keys) VALUES (?,1,?,?,?,?,?,?,?,?,?)",
            ("mine", "auditory", i, f"s{i}", "[]", words, "f", "{}", 1.0, "k"),
        )
    conn.execute("COMMIT")
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    conn.close()
    return expected


def _corrupt_middle(db: Path, nbytes: int = 200 * 1024) -> None:
    size = db.stat().st_size
    assert size > 3 * nbytes, size
    with open(db, "r+b") as fh:
        fh.seek(size // 2)
        fh.write(random.Random(1).randbytes(nbytes))
    dbhealth.forget(db)


def test_busy_database_is_one_clear_error_after_bounded_retries(tmp_path: Path) -> None:
    root = tmp_path / "home"
    Store.open(root).close()
    libdb.connect(root / "kuri.sqlite3").close()  # the catalog's tables exist, as in use
    holder = sqlite3.connect(root / "kuri.sqlite3", isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    holder.execute("INSERT INTO users (name, created) VALUES ('holder', 0)")
    try:
        store = Store.open(root, timeout_s=0.2)
        t0 = time.monotonic()
        with pytest.raises(dbhealth.DatabaseBusyError, match="data directory is busy"):
            store.finalize("ann", "idle", "kinetic", "kinetic:1")
        assert time.monotonic() - t0 < 0.2 * dbhealth.BUSY_ATTEMPTS + 2.0
        store.close()
        t0 = time.monotonic()
        proc = cli(
            "signals",
            "set",
            "--user",
            "ann",
            "--signal",
            "idle",
            "--kinetic",
            "kinetic:1",
            "--data-dir",
            str(root),
            timeout=60,
        )
        line = one_error_line(proc)
        assert "busy" in line and "another kuri-customizer is writing" in line
        assert time.monotonic() - t0 < dbhealth.BUSY_TIMEOUT_S * dbhealth.BUSY_ATTEMPTS + 15
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    with Store.open(root) as store:
        assert [u.name for u in store.list_users()] == []  # nothing half-written


def test_damaged_database_refused_and_doctor_salvages_users(tmp_path: Path) -> None:
    root = tmp_path / "home"
    expected = _populated(root)
    db = root / "kuri.sqlite3"
    _corrupt_middle(db)
    damaged = _sha(db)
    for args in (
        ["library", "search", "bell"],
        ["user", "list"],
        ["library", "stats"],
        ["signals", "set", "--user", "ann", "--signal", "idle", "--kinetic", "kinetic:3"],
    ):
        line = one_error_line(cli(*args, "--data-dir", str(root)))
        assert "damaged" in line and "doctor" in line, (args, line)
    assert _sha(db) == damaged  # nothing was written into it
    proc = cli("doctor", "--json", "--data-dir", str(root))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["status"] == "repaired"
    kept = [Path(p) for p in report["kept"]]
    assert kept and _sha(kept[0]) == damaged
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    conn.close()
    with Store.open(root) as store:
        assert [x.name for x in store.list_users()] == expected["users"]
        assert {u: str(store.final_signals(u)) for u in ("ann", "bob")} == expected["finals"]
        assert {u: store.counts(u)["tries"] for u in ("ann", "bob")} == expected["tries"]
        assert store.ui_state("ann") == {"signal": "idle"}
    proc = cli("user", "list", "--data-dir", str(root))
    assert proc.returncode == 0 and "ann" in proc.stdout
    proc = cli("doctor", "--data-dir", str(root))
    assert proc.returncode == 0 and "ok" in proc.stdout


@pytest.mark.parametrize("sign", ["models", "exports", "wal"])
def test_zero_length_database_with_earlier_use_is_refused(tmp_path: Path, sign: str) -> None:
    root = tmp_path / "home"
    with Store.open(root) as store:
        store.user("ann")
    if sign == "wal":
        (root / "kuri.sqlite3-wal").write_bytes(b"\0" * 4096)
    else:
        (root / sign / "x").mkdir(parents=True)
        (root / sign / "x" / "f.bin").write_bytes(b"1")
    (root / "kuri.sqlite3").write_bytes(b"")
    with pytest.raises(KuriError, match="empty .0 bytes.*used before.*move it aside"):
        Store.open(root)
    line = one_error_line(cli("user", "list", "--data-dir", str(root)))
    assert "used before" in line
    assert (root / "kuri.sqlite3").stat().st_size == 0  # not silently re-initialised


def test_zero_length_database_in_unused_dir_starts_fresh(tmp_path: Path) -> None:
    root = tmp_path / "home"
    root.mkdir()
    (root / "kuri.sqlite3").write_bytes(b"")
    with Store.open(root) as store:
        assert store.list_users() == []


def test_sqlite_errors_are_classified_for_their_one_line() -> None:
    assert dbhealth.is_busy(sqlite3.OperationalError("database is locked"))
    assert dbhealth.is_damage(sqlite3.DatabaseError("database disk image is malformed"))
    assert dbhealth.is_damage(sqlite3.OperationalError("vtable constructor failed: lib_fts"))
    assert not dbhealth.is_damage(sqlite3.IntegrityError("UNIQUE constraint failed: users.name"))
    assert not dbhealth.is_damage(sqlite3.OperationalError("database or disk is full"))
    err = dbhealth.as_kuri_error(sqlite3.DatabaseError("database disk image is malformed"), "x")
    assert isinstance(err, dbhealth.DatabaseDamagedError) and "doctor" in str(err)


def test_openers_racing_on_a_new_data_directory_all_get_wal(tmp_path: Path) -> None:
    """Turning a new file to WAL needs an exclusive lock that SQLite refuses at once (no busy
    wait) when openers race; every opener must still succeed."""
    import threading

    for round_ in range(6):
        root = tmp_path / f"home{round_}"
        root.mkdir()
        errors: list[BaseException] = []
        barrier = threading.Barrier(4)

        def open_both(
            root: Path = root,
            barrier: threading.Barrier = barrier,
            errors: list[BaseException] = errors,
        ) -> None:
            try:
                barrier.wait()
                conn = libdb.connect(root / "kuri.sqlite3")
                store = Store.open(root)
                store.finalize("ann", "idle", "kinetic", "kinetic:1")
                store.close()
                conn.close()
            except BaseException as exc:  # reported below
                errors.append(exc)

        threads = [threading.Thread(target=open_both) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors, errors
        check = sqlite3.connect(root / "kuri.sqlite3")
        assert check.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        check.close()


def test_a_journal_mode_change_held_off_forever_is_one_busy_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    db_path = tmp_path / "kuri.sqlite3"
    holder = sqlite3.connect(db_path, isolation_level=None)
    holder.execute("CREATE TABLE t (x)")
    holder.execute("BEGIN EXCLUSIVE")
    monkeypatch.setattr(dbhealth, "WAL_DEADLINE_S", 0.3)
    conn = sqlite3.connect(db_path, timeout=0.05, isolation_level=None)
    try:
        t0 = time.monotonic()
        with pytest.raises(dbhealth.DatabaseBusyError, match="data directory is busy"):
            dbhealth.enable_wal(conn, path=db_path)
        assert time.monotonic() - t0 < 2.0
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    dbhealth.enable_wal(conn, path=db_path)  # the lock is gone: it switches
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()
