"""The cold start: what each signal gets before any evidence, and how it meets the evidence.

Real parts: the built-in library (``fresh_home``), the shipped word affinities and default
features, a real SQLite store where the app's path is tested.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from kuri_customizer.learning.preference.diversity import attribute_groups
from kuri_customizer.learning.preference.explain import Explanation
from kuri_customizer.learning.preference.priors import (
    SIGNAL_VOCABULARY,
    Prior,
    SignalPrior,
    behavior_words,
    library_priors,
    signal_scores,
)
from kuri_customizer.learning.preference.suggest import EVIDENCE_HALF, PRIOR_BLEND, Suggester
from kuri_customizer.learning.preference.whole_signal import whole_signal_triples
from kuri_customizer.names import MODALITIES, SIGNALS, BehaviorRef, Modality, Signal

if TYPE_CHECKING:
    from kuri_customizer.library.catalog import Library
    from tests.preference.conftest import FakeStore

LibHome = tuple[Path, "Library"]
"""(data dir, its open library) of a writable copy of the built library."""


@pytest.fixture(scope="module")
def lib_home(library_home: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[LibHome]:
    """A writable copy of the built library (module scope: the prior is computed once)."""
    from kuri_customizer.library import clone_data_dir, open_library

    root = clone_data_dir(library_home, tmp_path_factory.mktemp("priors") / "home")
    lib = open_library(root, build=False)
    yield root, lib
    lib.close()


def test_every_signal_has_a_vocabulary_with_its_own_name() -> None:
    for s in SIGNALS:
        vocab = SIGNAL_VOCABULARY[s]
        assert s.value in vocab and vocab[s.value] == max(vocab.values())
        assert all(0 < w <= 2 for w in vocab.values())


def test_tag_matches_rank_a_behavior_first_for_its_signal() -> None:
    words = [["scan", "left"], ["still", "calm"], ["nod", "yes", "happy"], ["attention"], []]
    scores, top = signal_scores(words, text=False)
    assert scores.shape == (5, 4)
    order = [int(np.argmax(scores[:, j])) for j in range(4)]
    assert order == [1, 0, 2, 3]  # idle, searching, has_item, has_info
    assert top[0][1] == "scan, left" and top[4] == ["", "", "", ""]


def test_behavior_words_are_tags_then_name_and_description_words() -> None:
    ws = behavior_words("Scan left", ("head", "scan"), "Head looks left; linear.")
    assert ws[:2] == ["head", "scan"] and "left" in ws and "linear" in ws and "the" not in ws


def test_cold_start_is_deterministic(lib_home: LibHome) -> None:
    from kuri_customizer.learning.preference import priors

    root, lib = lib_home
    first = library_priors(root, lib, Modality.KINETIC)
    priors._CACHE.clear()
    for f in (root / "cache" / "learning").glob("prior-*.npz"):
        f.unlink()
    again = library_priors(root, lib, Modality.KINETIC)
    assert [str(r) for r in first["refs"]] == [str(r) for r in again["refs"]]
    assert np.array_equal(first["scores"], again["scores"])
    priors._CACHE.clear()
    from_disk = library_priors(root, lib, Modality.KINETIC)  # read back from the disk cache
    assert np.array_equal(first["scores"], from_disk["scores"])


@pytest.mark.parametrize("modality", list(MODALITIES))
def test_idle_and_searching_differ_and_each_fits_its_words(lib_home: LibHome, modality) -> None:
    root, lib = lib_home
    prior = SignalPrior(root, lib)
    tops = {}
    for s in SIGNALS:
        p = prior.prior(s, modality)
        assert p is not None and p.scores.shape == (lib.count(modality),)
        tops[s] = list(np.argsort(-p.scores, kind="stable")[:10])
        assert all(p.words[i] for i in tops[s])  # each of the top ten matches a signal word
    assert tops[Signal.IDLE] != tops[Signal.SEARCHING]
    assert len({tuple(t) for t in tops.values()}) == 4


def _features(lib, modality, d=8, seed=0):
    refs = lib.refs(modality)
    rng = np.random.default_rng(seed)
    return refs, rng.standard_normal((len(refs), d)).astype(np.float32)


def test_before_evidence_the_suggester_ranks_by_the_prior_and_says_which_word(
    lib_home: LibHome, fake_store: FakeStore
) -> None:
    root, lib = lib_home
    refs, feats = _features(lib, Modality.KINETIC)
    fake_store.users += ["ann"]
    prior = SignalPrior(root, lib)
    sug = Suggester(
        fake_store,
        lambda m, s: (refs, feats),
        user="ann",
        n_particles=128,
        prior=prior,
        library=lib,
    )
    out_refs, scores, allowed, basis = sug.ranking("searching", "kinetic")
    p = prior.prior("searching", "kinetic")
    assert p is not None
    assert basis == "signal" and allowed.all() and np.allclose(scores, p.scores)
    top = sug.suggest("searching", "kinetic", top=5)
    assert {s.basis for s in top} == {"signal"}
    for s in top:
        assert s.explanation is not None and s.explanation.ref is None and s.explanation.word
        assert s.explanation.word.split(", ")[0] in s.explanation.render()
    assert sug.order("searching", "kinetic", refs[:50])[0] == max(
        refs[:50], key=lambda r: p.scores[r.id]
    )
    best = [out_refs[int(i)] for i in np.argsort(-scores, kind="stable")[:100]]
    assert sug.top("searching", "kinetic", 100) == best


def test_the_prior_is_blended_in_and_fades_with_answers(
    lib_home: LibHome, fake_store: FakeStore
) -> None:
    root, lib = lib_home
    refs, feats = _features(lib, Modality.KINETIC)
    fake_store.users += ["ann", "bo"]
    prior = SignalPrior(root, lib)
    p = prior.prior("idle", "kinetic")
    assert p is not None

    def make() -> Suggester:
        return Suggester(
            fake_store, lambda m, s: (refs, feats), user="ann", n_particles=128, prior=prior
        )

    fake_store.finalize("bo", "idle", "kinetic", refs[3])
    _, pop_scores, _, basis = make().ranking("idle", "kinetic")
    assert basis == "population"
    centred = feats - feats.mean(axis=0)  # the Suggester centres the features
    unit = centred / np.linalg.norm(centred, axis=1, keepdims=True)
    sim = unit @ unit[3]
    z = (sim - sim.mean()) / sim.std()
    assert np.allclose(pop_scores, z + PRIOR_BLEND * p.scores, atol=1e-4)
    for k in range(4):
        opts = [refs[i] for i in (10 * k + 1, 10 * k + 2, 10 * k + 3)]
        fake_store.log_query_answer("ann", "idle", "kinetic", opts, opts[0])
    sug = make()
    _, post, _, basis = sug.ranking("idle", "kinetic")
    raw = sug.scores("idle", "kinetic")[1]
    zr = (raw - raw.mean()) / raw.std()
    assert basis == "posterior"
    before = z + PRIOR_BLEND * p.scores  # the evidence-free ordering, refined by 4 answers
    zb = (before - before.mean()) / before.std()
    keep = EVIDENCE_HALF / (EVIDENCE_HALF + 4)
    assert np.allclose(post, keep * zb + zr, atol=1e-4)


def test_no_prior_keeps_todays_behaviour(lib_home: LibHome, fake_store: FakeStore) -> None:
    _, lib = lib_home
    refs, feats = _features(lib, Modality.AUDITORY)
    fake_store.users += ["ann"]
    sug = Suggester(fake_store, lambda m, s: (refs, feats), user="ann", n_particles=128)
    _, scores, _, basis = sug.ranking("idle", "auditory")
    assert basis == "prior" and not scores.any()
    assert sug.order("idle", "auditory", refs[:20]) == refs[:20]


@pytest.mark.parametrize("modality", list(MODALITIES))
def test_no_near_duplicate_pair_in_a_top_five(
    lib_home: LibHome, fake_store: FakeStore, modality
) -> None:
    """On the real library with the app's features: no two of a top 5 are variants of one
    recipe (easing / palette / timbre / tempo) nor have feature cosine ≥ .95."""
    from kuri_customizer.learning.preference.suggest import default_suggester

    root, lib = lib_home
    fake_store.users += ["ann"]
    sug = default_suggester(fake_store, root, lib, user="ann", n_particles=128)
    for signal in SIGNALS:
        top = sug.suggest(signal, modality, top=5)
        assert len(top) == 5
        recs = lib.get_many([s.ref for s in top])
        groups = attribute_groups(recs)
        assert len(set(groups.tolist())) == 5, [b.name for b in recs]
        st = sug._synced(signal, modality)
        f = st.feats[[st.index[s.ref] for s in top]]
        u = f / np.linalg.norm(f, axis=1, keepdims=True)
        sims = u @ u.T
        assert sims[~np.eye(5, dtype=bool)].max() < 0.95


def test_attribute_groups_join_variants_of_one_recipe_only(lib_home: LibHome) -> None:
    _, lib = lib_home
    recs = lib.get_many([BehaviorRef.builtin("kinetic", i) for i in range(10)])
    g = attribute_groups(recs)
    assert g.tolist() == [0] * 5 + [1] * 5  # ids 0–4 differ only in easing


def test_each_explanation_says_what_the_pair_shares(
    lib_home: LibHome, fake_store: FakeStore
) -> None:
    from kuri_customizer.learning.preference.suggest import default_suggester

    root, lib = lib_home
    fake_store.users += ["ann"]
    fake_store.sets.append(_presented(1, "ann", "auditory", [0, 1, 2, 3], explored=[36, 37]))
    sug = default_suggester(fake_store, root, lib, user="ann", n_particles=128)
    top = sug.suggest("idle", "auditory", top=5)
    assert {s.basis for s in top} == {"tries"}
    texts = [s.explanation.render(lambda r: lib.get(r).name) for s in top if s.explanation]
    assert len(texts) == 5 and all("that you tried" in t for t in texts)
    assert all(s.explanation is not None and s.explanation.shared for s in top)


def _presented(pid, user, modality, ignored, *, explored):
    import time

    from kuri_customizer.store.records import PresentedSet

    shown = tuple(BehaviorRef.builtin(modality, i) for i in list(ignored) + list(explored))
    ex = tuple(BehaviorRef.builtin(modality, i) for i in explored)
    ig = tuple(r for r in shown if r not in ex)
    fields = PresentedSet.__dataclass_fields__
    kw = {
        "id": pid,
        "user": user,
        "signal": Signal.IDLE,
        "modality": Modality(modality),
        "time": time.time(),
        "shown": shown,
        "explored": ex,
        "ignored": ig,
        "context": "search",
    }
    return PresentedSet(**{k: v for k, v in kw.items() if k in fields})


def test_explanations_render_names_and_signal_words() -> None:
    ref = BehaviorRef.builtin("visual", 4)
    e = Explanation(ref, 0.9, "you tried", shared=("motion", "colours", "tempo"))
    assert (
        e.render(lambda r: "Star spin")
        == "resembles “Star spin” that you tried (same motion, colours)"
    )
    assert Explanation(ref, 0.5, "finalized by bo").text == "resembles visual:4, finalized by bo"
    w = Explanation(None, 0.0, "signal", word="scan", signal="searching")
    assert w.render() == "matches “scan”, a word for searching"
    two = Explanation(None, 0.0, "signal", word="still, soft", signal="idle")
    assert two.render() == "matches “still” and “soft”, words for idle"


def test_whole_signal_triples_favour_parts_finalized_together() -> None:
    refs = {m: [BehaviorRef.builtin(m, i) for i in range(4)] for m in MODALITIES}
    flat = {
        m: ({r: i for i, r in enumerate(refs[m])}, np.array([1.0, 0.9, 0.0, -1.0]))
        for m in MODALITIES
    }
    cands = {m: refs[m][:2] for m in MODALITIES}
    alone = whole_signal_triples(flat, cands, [], top=3)
    assert alone[0][0] == {m: refs[m][0] for m in MODALITIES}
    assert all(
        sum(a[0][m] == b[0][m] for m in MODALITIES) < 2
        for i, a in enumerate(alone)
        for b in alone[i + 1 :]
    )
    finals: list[tuple[str, dict[Modality, BehaviorRef | None]]] = [
        ("bo", {m: refs[m][2] for m in MODALITIES}),
        ("cy", {m: refs[m][2] for m in MODALITIES}),
    ]
    together = whole_signal_triples(flat, cands, finals, top=3, bonus=1.0)
    assert together[0][0] == {
        m: refs[m][2] for m in MODALITIES
    }  # 3 pairs × 2 users × 1 = 6 > 3 × 1.0
    assert together[0][1] == pytest.approx(0.0 + 6.0)


def test_prior_dataclass_reason() -> None:
    p = Prior((BehaviorRef.builtin("kinetic", 0),), np.zeros(1), ("scan",))
    assert "scan" in p.reason(0, Signal.SEARCHING)


def test_without_a_population_model_there_are_no_designer_finals(lib_home: LibHome) -> None:
    root, lib = lib_home
    assert SignalPrior(root, lib).designer_finals("idle", "kinetic") == []


@pytest.mark.study
def test_the_study_designers_finals_join_the_population(
    lib_home: LibHome, study_dir: Path, fake_store: FakeStore
) -> None:
    from kuri_customizer.learning.study import load_final_signals

    root, lib = lib_home
    prior = SignalPrior(root, lib, study_dir=study_dir)
    got = prior.designer_finals("searching", "kinetic")
    want = {
        f.kinetic
        for f in load_final_signals(study_dir)
        if f.signal is Signal.SEARCHING and f.kinetic is not None
    }
    assert {r.id for r in got} == want and all(r.collection == "builtin" for r in got)
    refs, feats = _features(lib, Modality.KINETIC)
    fake_store.users += ["ann"]
    sug = Suggester(
        fake_store, lambda m, s: (refs, feats), user="ann", n_particles=128, prior=prior
    )
    top = sug.suggest("searching", "kinetic", top=3)
    assert {s.basis for s in top} == {"population"}
    assert all(
        s.explanation and s.explanation.source == "finalized by a study designer" for s in top
    )


def test_the_first_quick_choice_comes_from_the_best_of_the_ordering(
    lib_home: LibHome, fake_store: FakeStore
) -> None:
    root, lib = lib_home
    refs, feats = _features(lib, Modality.VISUAL)
    fake_store.users += ["ann"]
    sug = Suggester(
        fake_store,
        lambda m, s: (refs, feats),
        user="ann",
        n_particles=128,
        prior=SignalPrior(root, lib),
    )
    _, scores, _, _ = sug.ranking("has_info", "visual")
    best = {refs[int(i)] for i in np.argsort(-scores, kind="stable")[:500]}
    opts = sug.next_query("has_info", "visual")
    assert len(set(opts)) == 3 and set(opts) <= best
    fake_store.log_query_answer("ann", "has_info", "visual", opts, None)
    after = sug.next_query("has_info", "visual")  # 50 best + a uniform rest from now on
    assert len(set(after)) == 3 and not set(after) & set(opts)
