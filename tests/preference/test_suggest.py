"""The Suggester: store events → posterior → ranked, diverse, explained suggestions."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.suggest import Suggester
from kuri_customizer.names import BehaviorRef, Modality, Signal

if TYPE_CHECKING:
    from tests.preference.conftest import FakeStore

N_ITEMS, DIM, BELL_RATE = 3000, 16, 0.08
Items = tuple[list[BehaviorRef], np.ndarray, np.ndarray]
"""(refs, features, which are bells) of the synthetic library."""


def _library(seed: int = 0) -> Items:
    rng = np.random.default_rng(seed)
    bell = rng.random(N_ITEMS) < BELL_RATE
    feats = rng.standard_normal((N_ITEMS, DIM)).astype(np.float32)
    feats[:, 0] = bell * 2.0  # a binary feature dimension standing for tag "bell"
    refs = [BehaviorRef.builtin("auditory", i) for i in range(N_ITEMS)]
    return refs, feats, bell


@pytest.fixture
def library() -> Items:
    return _library()


def _provider(refs, feats):
    return lambda modality, signal: (refs, feats)


def _answer_like_a_bell_lover(
    options: list[BehaviorRef], bell: np.ndarray, feats: np.ndarray
) -> BehaviorRef | None:
    with_bell = [r for r in options if bell[r.id]]
    if not with_bell:
        return None
    return max(with_bell, key=lambda r: float(feats[r.id, 1]))  # mild second preference


def test_scripted_bell_lover_moves_the_suggestions(fake_store: FakeStore, library: Items) -> None:
    refs, feats, bell = library
    fake_store.users += ["alice"]
    sug = Suggester(fake_store, _provider(refs, feats), user="alice", seed=1, n_particles=256)
    before = [s.ref for s in sug.suggest("idle", "auditory", top=5)]
    for _ in range(15):
        options = sug.next_query("idle", "auditory")
        assert len(set(options)) == 3
        fake_store.log_query_answer(
            "alice", "idle", "auditory", options, _answer_like_a_bell_lover(options, bell, feats)
        )
    top = sug.suggest("idle", "auditory", top=5)
    n_bell = sum(bool(bell[s.ref.id]) for s in top)
    assert n_bell >= 3, (n_bell, [str(s.ref) for s in top])
    assert n_bell / 5 > 3 * BELL_RATE
    assert [s.ref for s in top] != before
    assert sug.n_evidence("idle", "auditory") == 15
    # the library is re-scored: bell items rank far above the rest on average
    _, scores, sigma = sug.scores("idle", "auditory")
    assert scores[bell].mean() > scores[~bell].mean()
    assert np.all(np.isfinite(sigma))
    # every suggestion is explained by something this user chose
    assert all(s.explanation is not None and s.explanation.source == "you chose" for s in top)
    # options lists get ordered by it
    ordered = sug.order("idle", "auditory", refs[:50])
    assert sum(bell[r.id] for r in ordered[:5]) >= sum(bell[r.id] for r in refs[:5])


def test_rejected_items_never_suggested_and_no_near_duplicates(fake_store: FakeStore) -> None:
    rng = np.random.default_rng(3)
    base = rng.standard_normal((200, 8)).astype(np.float32)
    feats = np.vstack([base, base + 1e-4])  # every item has a near-duplicate twin
    refs = [BehaviorRef.builtin("kinetic", i) for i in range(400)]
    fake_store.users += ["bob"]
    sug = Suggester(fake_store, _provider(refs, feats), user="bob", seed=0, n_particles=128)
    w = rng.standard_normal(8)
    order = np.argsort(-(feats @ w))
    best3 = [refs[i] for i in order[:3]]
    fake_store.log_query_answer("bob", "searching", "kinetic", best3, None)  # rejects all three
    for _ in range(8):
        opts = sug.next_query("searching", "kinetic")
        choice = max(opts, key=lambda r: float(feats[r.id] @ w))
        fake_store.log_query_answer("bob", "searching", "kinetic", opts, choice)
    top = sug.suggest("searching", "kinetic", top=8)
    got = {s.ref for s in top}
    assert not got & set(best3)
    ids = sorted(s.ref.id % 200 for s in top)
    assert len(ids) == len(set(ids)), "twins (near-duplicates) suggested together"


def test_incremental_refresh_is_fast_and_tracks_new_events(
    fake_store: FakeStore, library: Items
) -> None:
    refs, feats, bell = library
    fake_store.users += ["carol"]
    sug = Suggester(fake_store, _provider(refs, feats), user="carol", seed=2, n_particles=256)
    sug.suggest("has_item", "auditory")
    times = []
    for i in range(12):
        opts = [refs[3 * i], refs[3 * i + 1], refs[3 * i + 2]]
        fake_store.log_query_answer("carol", "has_item", "auditory", opts, opts[i % 3])
        t = time.perf_counter()
        sug.suggest("has_item", "auditory", top=5)
        times.append(time.perf_counter() - t)
    assert sug.n_evidence("has_item", "auditory") == 12
    # generous bound for a loaded CI machine; the benchmark measures the real p95
    assert float(np.median(times)) < 0.5
    # new features (a retrained model) rebuild the posterior from the stored events
    feats2 = feats * 2.0
    sug.features = _provider(refs, feats2)
    assert sug.n_evidence("has_item", "auditory") == 12
    fake_store.log_ranking("carol", "has_item", "auditory", refs[100:105])
    assert sug.n_evidence("has_item", "auditory") == 13
    top = sug.suggest("has_item", "auditory", top=10)
    assert refs[100] not in {s.ref for s in top}  # worst of a ranking counts as rejected


def test_population_exemplars_and_whole_signal(fake_store: FakeStore, library: Items) -> None:
    refs, feats, bell = library
    fake_store.users += ["dan", "eve", "fay"]
    kin = [BehaviorRef.builtin("kinetic", i) for i in range(N_ITEMS)]
    vis = [BehaviorRef.builtin("visual", i) for i in range(N_ITEMS)]
    by_mod = {Modality.AUDITORY: refs, Modality.KINETIC: kin, Modality.VISUAL: vis}
    fake_store.finalize("eve", "idle", "auditory", refs[7])
    fake_store.finalize("eve", "idle", "kinetic", kin[9])
    fake_store.finalize("eve", "idle", "visual", None)
    fake_store.finalize("fay", "idle", "auditory", refs[8])
    sug = Suggester(fake_store, lambda m, s: (by_mod[m], feats), user="dan", seed=0, n_particles=64)
    top = sug.suggest(Signal.IDLE, Modality.AUDITORY, top=3)
    assert len(top) == 3
    assert all(
        s.explanation is not None and s.explanation.source.startswith("finalized by") for s in top
    )
    assert "resembles" in top[0].explanation.text  # type: ignore[union-attr]
    # before any evidence the shown score is the one the list is ranked by
    assert {s.basis for s in top} == {"population"}
    centered = feats - feats.mean(axis=0)
    unit = centered / np.linalg.norm(centered, axis=1, keepdims=True)
    for s in top:
        want = float((unit[refs.index(s.ref)] @ unit[[7, 8]].T).mean())
        assert s.score == pytest.approx(want, abs=1e-6)
    nobody = Suggester(fake_store, _provider(refs, feats), user="dan", seed=0, n_particles=64)
    assert {s.basis for s in nobody.suggest(Signal.HAS_INFO, Modality.AUDITORY, top=3)} == {"prior"}
    whole = sug.suggest_signal("idle")
    assert set(whole.best) == set(Modality)
    assert all(v is not None for v in whole.best.values())
    assert [u for u, _, _ in whole.from_users] and {u for u, _, _ in whole.from_users} <= {
        "eve",
        "fay",
    }
    with pytest.raises(ValidationError):
        sug.suggest("idle", "auditory", top=0)
    bad = Suggester(fake_store, lambda m, s: (refs, np.full((N_ITEMS, 2), np.nan)), user="dan")
    with pytest.raises(ValidationError):
        bad.suggest("idle", "auditory")


def test_works_with_the_real_store(tmp_path: Path, library: Items) -> None:
    from kuri_customizer.store import Store

    refs, feats, bell = library
    store = Store.open(tmp_path)
    try:
        store.user("gus")
        sug = Suggester(store, _provider(refs, feats), user="gus", seed=0, n_particles=128)
        for _ in range(5):
            opts = sug.next_query("has_info", "auditory")
            store.log_query_answer(
                "gus", "has_info", "auditory", opts, _answer_like_a_bell_lover(opts, bell, feats)
            )
        pid = store.log_presented("gus", "has_info", "auditory", refs[:20], context="search")
        store.log_try("gus", pid, refs[3])
        store.log_ranking("gus", "has_info", "auditory", refs[20:25])
        assert sug.n_evidence("has_info", "auditory") == 6
        top = sug.suggest("has_info", "auditory", top=5)
        assert len(top) == 5
        weak = Suggester(
            store,
            _provider(refs, feats),
            user="gus",
            seed=0,
            n_particles=128,
            exploration_weight=0.3,
        )
        assert weak.n_evidence("has_info", "auditory") == 7
    finally:
        store.close()


def test_equal_features_in_a_new_array_keep_the_posterior(
    fake_store: FakeStore, library: Items
) -> None:
    refs, feats, _ = library
    fake_store.users += ["hal"]
    sug = Suggester(fake_store, lambda m, s: (refs, feats.copy()), user="hal", n_particles=64)
    fake_store.log_query_answer("hal", "idle", "auditory", refs[:3], refs[0])
    model = sug.model("idle", "auditory")
    assert sug.sync("idle", "auditory") == 0
    assert sug.model("idle", "auditory") is model
    fake_store.log_query_answer("hal", "idle", "auditory", refs[3:6], None)
    assert sug.sync("idle", "auditory") == 1
    assert sug.model("idle", "auditory") is model and model.n_factors == 2


def test_before_any_answer_suggestions_resemble_what_the_user_tried(
    fake_store: FakeStore, library: Items, monkeypatch: pytest.MonkeyPatch
) -> None:
    from kuri_customizer.learning.preference import suggest as suggest_module
    from kuri_customizer.store.records import PresentedSet

    monkeypatch.setattr(suggest_module, "POPULATION_WITH_TRIES", 0.0)  # tries alone

    refs, feats, bell = library
    fake_store.users += ["hal", "ivy"]
    fake_store.finalize("ivy", "searching", "auditory", refs[40])  # another user's final
    sug = Suggester(fake_store, _provider(refs, feats), user="hal", seed=0, n_particles=64)
    assert {s.basis for s in sug.suggest("searching", "auditory", top=3)} == {"population"}
    tried = [refs[5], refs[9]]
    fake_store.sets.append(
        PresentedSet(
            1,
            "hal",
            Signal.SEARCHING,
            Modality.AUDITORY,
            "search",
            0.0,
            tuple(refs[:20]),
            tuple(tried),
            tuple(r for r in refs[:20] if r not in tried),
        )  # fmt: skip
    )
    top = sug.suggest("searching", "auditory", top=5, diversity=0.0)
    assert {s.basis for s in top} == {"tries"}
    assert not {s.ref for s in top} & set(tried)  # the user knows those already
    centered = feats - feats.mean(axis=0)
    unit = centered / np.linalg.norm(centered, axis=1, keepdims=True)
    near = (unit @ unit[[5, 9]].T).max(axis=1)
    near[[5, 9]] = -np.inf
    assert top[0].ref == refs[int(np.argmax(near))]
    assert top[0].score == pytest.approx(float(near.max()), abs=1e-6)
    assert all(s.score > np.percentile(near[np.isfinite(near)], 99) for s in top)
    # the first answer switches to the posterior
    fake_store.log_query_answer("hal", "searching", "auditory", refs[100:103], refs[101])
    assert {s.basis for s in sug.suggest("searching", "auditory", top=3)} == {"posterior"}


def test_a_full_top_k_even_when_the_best_candidates_are_near_duplicates(
    fake_store: FakeStore,
) -> None:
    rng = np.random.default_rng(0)
    n = 1000
    feats = rng.standard_normal((n, 8))
    far = 4.0 * feats[0] / np.linalg.norm(feats[0]) * np.sqrt(8)  # an extreme item...
    feats[:300] = far + 1e-3 * rng.standard_normal((300, 8))  # ... and 299 copies of it
    refs = [BehaviorRef.builtin("visual", i) for i in range(n)]
    fake_store.users.append("joy")
    sug = Suggester(fake_store, _provider(refs, feats), user="joy", seed=0, n_particles=64)
    # a user who loves that item: the 200 best candidates are all its near-duplicates
    for _ in range(6):
        opts = [refs[0], refs[500], refs[501]]
        fake_store.log_query_answer("joy", "idle", "visual", opts, refs[0])
    top = sug.suggest("idle", "visual", top=5)
    assert len(top) == 5 and len({s.ref for s in top}) == 5
    assert sum(s.ref.id < 300 for s in top) == 1  # one of the copies, then distinct items
    centered = feats - feats.mean(axis=0)
    unit = centered / np.linalg.norm(centered, axis=1, keepdims=True)
    ids = [s.ref.id for s in top]
    sims = unit[ids] @ unit[ids].T
    assert np.all(sims[np.triu_indices(5, 1)] < 0.95)
    # a library of nothing but copies still fills the list
    same = Suggester(
        fake_store, _provider(refs[:300], feats[:300]), user="joy", seed=0, n_particles=64
    )
    assert len(same.suggest("idle", "visual", top=5)) == 5


def test_tries_refine_the_population_ordering_instead_of_replacing_it(
    fake_store: FakeStore, library: Items
) -> None:
    from kuri_customizer.learning.preference.suggest import POPULATION_WITH_TRIES
    from kuri_customizer.store.records import PresentedSet

    refs, feats, _ = library
    fake_store.users += ["hal", "ivy"]
    fake_store.finalize("ivy", "searching", "auditory", refs[40])
    fake_store.sets.append(
        PresentedSet(1, "hal", Signal.SEARCHING, Modality.AUDITORY, "search", 0.0,
                     tuple(refs[:20]), (refs[5],), tuple(r for r in refs[:20] if r != refs[5]))
    )  # fmt: skip
    sug = Suggester(fake_store, _provider(refs, feats), user="hal", seed=0, n_particles=64)
    _, scores, allowed, basis = sug.ranking("searching", "auditory")
    centered = feats - feats.mean(axis=0)
    unit = centered / np.linalg.norm(centered, axis=1, keepdims=True)

    def z(x: np.ndarray) -> np.ndarray:
        return (x - x.mean()) / x.std()

    expected = z(unit @ unit[5]) + POPULATION_WITH_TRIES * z(unit @ unit[40])
    assert basis == "tries" and not allowed[5]
    assert np.allclose(scores, expected, atol=1e-6)  # no prior: not standardized again


def test_a_batch_defers_a_second_tempering_round_and_every_read_after_it_is_exact(
    library: Items,
) -> None:
    """Inside a batch (one page action) an update that tempers in several rounds runs one
    resample-move and the batch's own reads use that interim posterior; after the batch —
    settled by ``settle`` (the app's background) or by the next read — the posterior is the
    one an unbatched suggester holds for the same answers, bit for bit."""
    from tests.preference.conftest import FakeStore

    refs, feats, bell = library
    stores = FakeStore(users=["alice"]), FakeStore(users=["alice"])
    plain, batched = (
        Suggester(st, _provider(refs, feats), user="alice", seed=1, n_particles=256)
        for st in stores
    )
    options = batched.next_query("idle", "auditory")
    deferred = 0
    for i in range(40):
        choice = _answer_like_a_bell_lover(options, bell, feats)
        with batched.batch():
            for st in stores:
                st.log_query_answer("alice", "idle", "auditory", options, choice)
            options = batched.next_query("idle", "auditory")  # reads the interim posterior
            top = batched.top("idle", "auditory", 5)
            model = batched.model("idle", "auditory")
            if model.pending:
                deferred += 1
                assert not batched.pending()  # the batch in progress keeps its own
                assert batched.settle() == 0
        assert len(set(options)) == 3 and len(top) == 5
        if model.pending:
            assert batched.pending()
            if i % 2:
                assert batched.settle() == 1  # as the app's background does
        mine = batched.model("idle", "auditory")  # a read after the batch: settled
        theirs = plain.model("idle", "auditory")
        assert not mine.pending and mine.n_resamples == theirs.n_resamples
        assert np.array_equal(mine.samples, theirs.samples)
        assert np.array_equal(
            batched.scores("idle", "auditory")[1], plain.scores("idle", "auditory")[1]
        )
    assert deferred >= 1  # the run holds answers that temper in two rounds
