"""Whole-signal suggestions: truly different triples, each with its own reason.

Pure tests of :mod:`kuri_customizer.learning.preference.whole_signal` and one through the app's
``Suggester`` on the built-in library (``library_home``) with other users' finals.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from kuri_customizer.learning.preference.diversity import attribute_groups
from kuri_customizer.learning.preference.explain import Explanation
from kuri_customizer.learning.preference.whole_signal import (
    explain_triple,
    near_duplicates,
    whole_signal_triples,
)
from kuri_customizer.names import MODALITIES, BehaviorRef, Modality

if TYPE_CHECKING:
    from kuri_customizer.library.catalog import Library
    from tests.preference.conftest import FakeStore

V, A, K = Modality.VISUAL, Modality.AUDITORY, Modality.KINETIC


def _refs(n: int = 5) -> dict[Modality, list[BehaviorRef]]:
    return {m: [BehaviorRef.builtin(m, i) for i in range(n)] for m in MODALITIES}


def _scores(per: dict[Modality, list[float]]) -> dict:
    return {
        m: ({BehaviorRef.builtin(m, i): i for i in range(len(v))}, np.array(v))
        for m, v in per.items()
    }


def _no_shared_part(triples) -> bool:
    return all(
        a[0][m] != b[0][m] for i, a in enumerate(triples) for b in triples[i + 1 :] for m in a[0]
    )


def test_no_two_shown_triples_share_a_part() -> None:
    """One sound far ahead of the rest: before, every shown triple held it."""
    refs = _refs(4)
    flat = _scores({V: [1.0, 0.9, 0.8, 0.0], A: [3.0, 0.0, -0.1, -0.2], K: [1.0, 0.9, 0.8, 0.0]})
    cands = {m: refs[m][:4] for m in MODALITIES}
    got = whole_signal_triples(flat, cands, [], top=3)
    assert len(got) == 3
    assert got[0][0] == {m: refs[m][0] for m in MODALITIES}
    assert _no_shared_part(got)
    assert [t[0][A] for t in got] == refs[A][:3]  # the next-best sounds, in order
    assert got[0][1] >= got[1][1] >= got[2][1]


def test_near_duplicate_parts_are_kept_apart() -> None:
    """Heads 0 and 1 differ only in easing: never both among the shown triples."""
    refs = _refs(5)
    flat = _scores({m: [1.0, 0.95, 0.5, 0.4, 0.0] for m in MODALITIES})
    cands = {m: refs[m][:5] for m in MODALITIES}
    near = near_duplicates(np.array([0, 0, 1, 2, 3]), np.eye(5), {r: r.id for r in refs[K]})
    got = whole_signal_triples(
        flat, cands, [], top=3, near=lambda a, b: a.modality is K and near(a, b)
    )
    heads = [t[0][K] for t in got]
    assert len(got) == 3 and _no_shared_part(got)
    assert refs[K][1] not in heads and heads == [refs[K][0], refs[K][2], refs[K][3]]
    assert [t[0][V] for t in got] == refs[V][:3]  # screens are not near-duplicates here


def test_near_duplicates_by_feature_cosine() -> None:
    refs = [BehaviorRef("mine", K, i) for i in range(3)]
    unit = np.array([[1.0, 0.0], [0.96, 0.28], [0.0, 1.0]])
    near = near_duplicates(None, unit, {r: i for i, r in enumerate(refs)}, 0.95)
    assert near(refs[0], refs[1]) and not near(refs[0], refs[2])
    assert not near(refs[0], BehaviorRef("mine", K, 9))  # unknown: a duplicate of nothing


def test_falls_back_when_the_candidates_run_out() -> None:
    """Two heads only: the third triple must reuse one (fewer distinct parts than triples),
    and near-duplicates are allowed before parts are shared."""
    refs = _refs(4)
    flat = _scores({m: [1.0, 0.9, 0.8, 0.7] for m in MODALITIES})
    cands = {V: refs[V][:4], A: refs[A][:4], K: refs[K][:2]}
    got = whole_signal_triples(flat, cands, [], top=3)
    assert len(got) == 3 and _no_shared_part(got[:2])
    assert len({t[0][K] for t in got}) == 2
    assert all(
        sum(a[0][m] == b[0][m] for m in MODALITIES) <= 1 for a in got for b in got if a is not b
    )
    every = whole_signal_triples(flat, {m: refs[m][:3] for m in MODALITIES}, [], top=3,
                                 near=lambda a, b: True)  # fmt: skip
    assert len(every) == 3 and _no_shared_part(every)  # all near: distinct parts still win


def test_each_triple_is_explained_by_its_own_parts() -> None:
    refs = _refs(4)
    v, a, k = refs[V][0], refs[A][1], refs[K][2]
    finals: list[tuple[str, dict[Modality, BehaviorRef | None]]] = [
        ("bo", {V: refs[V][3], A: a, K: k}),
        ("cy", {V: v, A: a, K: k}),
        ("dan", {V: v, A: None, K: refs[K][0]}),
    ]
    tried = Explanation(refs[V][1], 0.8, "you tried", shared=("colours",))
    e = explain_triple({V: v, A: a, K: k}, finals, {v: tried}, signal="idle")
    assert e.together[0] == (("cy",), (v, a, k)) and e.together[1] == (("bo",), (a, k))
    assert e.render() == (
        "cy finalized this very signal; bo finalized this sound and head together; "
        "dan finalized this screen too"
    )
    alone = explain_triple({V: v, A: refs[A][0], K: refs[K][3]}, finals, {v: tried}, signal="idle")
    assert alone.render(lambda r: f"n{r.id}") == (
        "cy and dan finalized this screen"  # their other parts differ: only the screen
    )
    word = Explanation(None, 0.0, "signal", word="calm", signal="idle")
    mixed = explain_triple(
        {V: refs[V][2], K: refs[K][1]}, [], {refs[V][2]: tried, refs[K][1]: word}
    )
    assert mixed.render(lambda r: "Star spin") == (
        "the screen resembles “Star spin” that you tried (same colours); "
        "the head matches “calm”, a word for idle"
    )
    assert explain_triple({K: refs[K][1]}, [], {}, signal="idle").render() == "fits idle"


LibHome = tuple[Path, "Library"]


@pytest.fixture(scope="module")
def lib_home(library_home: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[LibHome]:
    from kuri_customizer.library import clone_data_dir, open_library

    root = clone_data_dir(library_home, tmp_path_factory.mktemp("whole") / "home")
    lib = open_library(root, build=False)
    yield root, lib
    lib.close()


def test_suggester_shows_different_whole_signals(lib_home: LibHome, fake_store: FakeStore) -> None:
    """Two users finalized one sound with variants of one head (ids 0 and 1 differ only in
    easing): before, both combinations were shown, sharing the sound."""
    from kuri_customizer.learning.preference.suggest import default_suggester

    root, lib = lib_home
    fake_store.users += ["ann", "bo", "cy"]
    sound = BehaviorRef.builtin(A, 40)
    for user, screen, head in (("bo", 10, 0), ("cy", 20, 1)):
        fake_store.finalize(user, "searching", V, BehaviorRef.builtin(V, screen))
        fake_store.finalize(user, "searching", A, sound)
        fake_store.finalize(user, "searching", K, BehaviorRef.builtin(K, head))
    sug = default_suggester(fake_store, root, lib, user="ann", n_particles=128)
    whole = sug.suggest_signal("searching")
    triples = whole.triples
    assert len(triples) == 3 and len(whole.why) == 3
    assert _no_shared_part(triples)
    for m in MODALITIES:
        parts = [t[0][m] for t in triples]
        groups = attribute_groups(lib.get_many(parts))
        assert len(set(groups.tolist())) == 3, [b.name for b in lib.get_many(parts)]
        st = sug._synced("searching", m)
        f = st.feats[[st.index[r] for r in parts]]
        u = f / np.linalg.norm(f, axis=1, keepdims=True)
        assert (u @ u.T)[~np.eye(3, dtype=bool)].max() < 0.95
    # the best is one user's whole signal; the other's shares the sound: said, not shown
    first = whole.why[0].render(lambda r: lib.get(r).name)
    assert triples[0][0][A] == sound and triples[0][0][K].id in (0, 1)
    other = "bo" if triples[0][0][K].id == 1 else "cy"
    assert first.endswith(f"finalized this very signal; {other} finalized this sound too")
    texts = [w.render(lambda r: lib.get(r).name) for w in whole.why]
    assert len(set(texts)) == 3 and all(texts)
