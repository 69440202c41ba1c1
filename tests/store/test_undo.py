"""Undo of the newest kept choice or quick-choice answer of a signal (one transaction)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.store import Store

V = [BehaviorRef.builtin(Modality.VISUAL, i) for i in range(4)]


def test_undo_takes_back_the_newest_of_the_signal(tmp_path: Path) -> None:
    store = Store.open(tmp_path)
    db = store.path
    try:
        store.user("ann")
        assert store.undo_last("ann", Signal.IDLE) is None
        store.finalize("ann", Signal.IDLE, Modality.VISUAL, V[0])
        store.finalize("ann", Signal.IDLE, Modality.VISUAL, V[1])
        store.finalize("ann", Signal.SEARCHING, Modality.VISUAL, V[2])
        store.log_query_answer("ann", Signal.IDLE, Modality.VISUAL, V[:3], V[2])
        # the answer is newest: it goes first, the kept choice stays
        assert store.undo_last("ann", Signal.IDLE) == ("answer", Modality.VISUAL, V[2])
        assert store.query_answers(user="ann") == []
        assert store.final_signals("ann")[Signal.IDLE][Modality.VISUAL] == V[1]
        # then the kept choices, newest first: the one before is current again
        assert store.undo_last("ann", Signal.IDLE) == ("finalization", Modality.VISUAL, V[1])
        assert store.final_signals("ann")[Signal.IDLE][Modality.VISUAL] == V[0]
        assert store.undo_last("ann", Signal.IDLE) == ("finalization", Modality.VISUAL, V[0])
        assert Signal.IDLE not in store.final_signals("ann")
        assert store.undo_last("ann", Signal.IDLE) is None
        # another signal is untouched
        assert store.final_signals("ann")[Signal.SEARCHING][Modality.VISUAL] == V[2]
    finally:
        store.close()
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_undo_of_left_out(tmp_path: Path) -> None:
    store = Store.open(tmp_path)
    try:
        store.user("bo")
        store.finalize("bo", Signal.HAS_INFO, Modality.AUDITORY, None)
        assert store.undo_last("bo", Signal.HAS_INFO) == ("finalization", Modality.AUDITORY, None)
        assert store.final_signals("bo") == {}
    finally:
        store.close()
