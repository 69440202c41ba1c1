"""Crash-safety harness: a scripted customization session killed with SIGKILL at random moments.

    report = run_kill_harness(workdir, kills=100, seed=0)
    print(report.kills, report.acknowledged, report.lost)     # lost must be 0

A child process (``python -m tests.harness.crashtest child DB ACKS SEED``) runs a
session through the Store API — searches, presented sets, tries, quick choices, rankings,
finalizations, page state — and, after each call returns, appends one JSON line naming the
event (and a value to compare) to the acknowledgement file with an unbuffered ``os.write``
(a killed process loses nothing it has written to the kernel). The parent kills it after a
seeded random delay, then checks that the database passes ``PRAGMA integrity_check``, opens
through :class:`Store`, and holds every acknowledged event with the acknowledged value. The
same database is reused by the next child, so recovery after each crash is exercised too.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.names import MODALITIES, SIGNALS

READY = "ready"


def child(db: Path, acks: Path, seed: int) -> None:
    """Run a scripted session forever (until killed), acknowledging every returned call."""
    from kuri_customizer.store import Store

    rng = np.random.default_rng(seed)
    fd = os.open(acks, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def ack(kind: str, ident: int, value: object) -> None:
        os.write(fd, (json.dumps({"k": kind, "id": ident, "v": value}) + "\n").encode())

    store = Store(db)
    os.write(fd, (json.dumps({"k": READY, "seed": seed}) + "\n").encode())
    user = f"user{seed % 3}"
    step = 0
    while True:
        step += 1
        sig = SIGNALS[int(rng.integers(len(SIGNALS)))]
        mod = MODALITIES[int(rng.integers(len(MODALITIES)))]
        query = f"q{seed}-{step}"
        sid = store.log_search(user, sig, mod, query, ["calm"])
        ack("search", sid, query)
        n = int(rng.integers(3, 101))
        ids = rng.choice(2000, size=n, replace=False)
        refs = [f"{mod.value}:{int(i)}" for i in ids]
        pid = store.log_presented(user, sig, mod, refs, context="search", search_id=sid)
        ack("presented", pid, [len(refs), refs[0]])
        for j in rng.choice(n, size=int(rng.integers(0, 4)), replace=False):
            tid = store.log_try(user, pid, refs[int(j)])
            ack("try", tid, refs[int(j)])
        kind = int(rng.integers(4))
        if kind == 0:
            opts = refs[:3]
            choice = None if rng.random() < 0.25 else opts[int(rng.integers(3))]
            qid = store.log_query_answer(user, sig, mod, opts, choice)
            ack("query_answer", qid, choice)
        elif kind == 1:
            items = refs[:5] if n >= 5 else refs
            rid = store.log_ranking(user, sig, mod, items, trial=step)
            ack("ranking", rid, [len(items), items[-1]])
        elif kind == 2:
            ref = None if rng.random() < 0.2 else refs[int(rng.integers(n))]
            fid = store.finalize(user, sig, mod, ref)
            ack("finalize", fid, ref)
        else:
            store.set_ui_state(user, {"step": step, "seed": seed})
            ack("ui_state", 0, [user, step, seed])


_CHECKS = {
    "search": "SELECT query FROM searches WHERE id = ?",
    "presented": "SELECT (SELECT COUNT(*) FROM presented_items WHERE set_id = ?1),"
    " (SELECT ref FROM presented_items WHERE set_id = ?1 AND position = 0)",
    "try": "SELECT ref FROM tries WHERE id = ?",
    "query_answer": "SELECT choice FROM query_answers WHERE id = ?",
    "ranking": "SELECT (SELECT COUNT(*) FROM ranking_items WHERE ranking_id = ?1),"
    " (SELECT ref FROM ranking_items WHERE ranking_id = ?1 ORDER BY position DESC LIMIT 1)",
    "finalize": "SELECT ref FROM finalizations WHERE id = ?",
}


@dataclass
class KillReport:
    """What the harness saw."""

    kills: int = 0
    """Children killed with SIGKILL."""
    acknowledged: int = 0
    """Events acknowledged by the children before they were killed (all runs)."""
    lost: int = 0
    """Acknowledged events missing (or different) in the database after a kill: must be 0."""
    integrity_failures: int = 0
    """Kills after which ``PRAGMA integrity_check`` was not ``ok`` or the store did not open."""
    events_in_db: int = 0
    """Event rows in the database at the end."""
    problems: list[str] = field(default_factory=list)
    """The first few failures, for the report."""
    seconds: float = 0.0
    """Wall time of the whole run."""


def verify(db: Path, acks: list[dict], children: list[int]) -> tuple[int, bool, list[str]]:
    """(lost, integrity ok, problems) of a database against acknowledged events.

    ``children`` are the children's seeds in start order: a page state may also be a later,
    unacknowledged write (the same child's next one, or a later child's) that committed just
    before a kill.
    """
    from kuri_customizer.errors import KuriError
    from kuri_customizer.store import Store

    problems: list[str] = []
    lost = 0
    last_state: dict[str, list] = {}
    try:
        conn = sqlite3.connect(db)
    except sqlite3.DatabaseError as exc:
        return len(acks), False, [f"database did not open: {exc}"]
    try:
        ok = conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        if not ok:
            problems.append("integrity_check failed")
        for a in acks:
            kind = a["k"]
            if kind == "ui_state":
                last_state[a["v"][0]] = a["v"]
                continue
            row = conn.execute(_CHECKS[kind], (a["id"],)).fetchone()
            got: Any = None if row is None else (list(row) if len(row) > 1 else row[0])
            if row is None or got != a["v"]:
                lost += 1
                if len(problems) < 5:
                    problems.append(f"{kind} {a['id']}: acknowledged {a['v']!r}, found {got!r}")
    except sqlite3.DatabaseError as exc:
        return len(acks), False, [*problems, f"database unreadable: {exc}"]
    finally:
        conn.close()
    try:
        with Store(db) as store:
            for user, (_, step, seed) in last_state.items():
                state = store.ui_state(user)
                order = {c: i for i, c in enumerate(children)}
                s_seed, s_step = state.get("seed"), int(state.get("step", -1))
                same = s_seed == seed and s_step >= step
                s_order = order.get(s_seed, -1) if isinstance(s_seed, int) else -1
                later = s_order > order.get(seed, len(children))
                if not (same or later):
                    lost += 1
                    problems.append(f"ui_state {user}: acknowledged step {step}, found {state}")
    except KuriError as exc:
        ok = False
        problems.append(f"store did not open: {exc}")
    return lost, ok, problems


def _read_acks(path: Path) -> list[dict]:
    out: list[dict] = []
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # a line cut by the kill was never acknowledged
    return out


def run_kill_harness(
    workdir: Path,
    *,
    kills: int = 100,
    seed: int = 0,
    max_delay_s: float = 0.4,
    ready_timeout_s: float = 30.0,
) -> KillReport:
    """Kill ``kills`` scripted sessions at seeded random moments and check the database.

    Args:
        workdir: an empty folder for the database and acknowledgement file.
        kills: how many children to kill.
        seed: seeds the kill delays and each child's session.
        max_delay_s: each child is killed uniformly in [0, max_delay_s] after it is ready.
        ready_timeout_s: how long a child may take to start.
    """
    rng = np.random.default_rng(seed)
    workdir.mkdir(parents=True, exist_ok=True)
    db, ack_path = workdir / "kuri.sqlite3", workdir / "acks.jsonl"
    report = KillReport()
    start = time.perf_counter()
    env = dict(os.environ)
    repo = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = repo + os.pathsep + env.get("PYTHONPATH", "")
    for k in range(kills):
        child_seed = int(rng.integers(2**31))
        before = len(_read_acks(ack_path))
        proc = subprocess.Popen(
            [sys.executable, "-m", "tests.harness.crashtest", "child", str(db)]
            + [str(ack_path), str(child_seed)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.perf_counter() + ready_timeout_s
        while len(_read_acks(ack_path)) == before and proc.poll() is None:
            if time.perf_counter() > deadline:
                break
            time.sleep(0.005)
        time.sleep(float(rng.uniform(0.0, max_delay_s)))
        if proc.poll() is not None:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            report.problems.append(f"child {k} exited by itself ({proc.returncode}): {err[-300:]}")
            report.integrity_failures += 1
            continue
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        if proc.stderr:
            proc.stderr.close()
        report.kills += 1
        all_acks = _read_acks(ack_path)
        acks = [a for a in all_acks if a.get("k") != READY]
        children = [int(a["seed"]) for a in all_acks if a.get("k") == READY]
        lost, ok, problems = verify(db, acks, children)
        report.acknowledged = len(acks)
        report.lost = max(report.lost, lost)
        report.integrity_failures += 0 if ok else 1
        for p in problems:
            if len(report.problems) < 10:
                report.problems.append(f"kill {k}: {p}")
    conn = sqlite3.connect(db)
    tables = ("searches", "presented_sets", "tries", "query_answers", "rankings", "finalizations")
    report.events_in_db = sum(
        conn.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0] for t in tables
    )
    conn.close()
    report.seconds = time.perf_counter() - start
    return report


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "child":
        child(Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4]))
    else:
        sys.exit("usage: python -m tests.harness.crashtest child DB ACKS SEED")
