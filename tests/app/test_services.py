"""The app's adapter to the learning layer: never blocks a click, says what is missing."""

from __future__ import annotations

import time
from dataclasses import dataclass

from kuri_customizer.app.session import ClientSession
from kuri_customizer.learning.preference.explain import Explanation
from kuri_customizer.names import BehaviorRef, Modality, Signal


@dataclass
class _Sug:
    ref: BehaviorRef
    score: float
    explanation: Explanation | None


class FakeSuggester:
    """Prefers higher ids; evidence = number of tries seen."""

    def __init__(self, user: str) -> None:
        self.user = user
        self.synced: list[tuple[Signal, Modality]] = []
        self.prepared: list[tuple[Signal, Modality]] = []

    def prepare(self, signal, modality):
        self.prepared.append((signal, modality))

    def sync(self, signal, modality):
        time.sleep(0.05)
        self.synced.append((signal, modality))

    def order(self, signal, modality, refs):
        return sorted(refs, key=lambda r: -r.id)

    def n_evidence(self, signal, modality):
        return 1

    def next_query(self, signal, modality, *, k=3):
        return [BehaviorRef.builtin(modality, i) for i in (7, 8, 9)][:k]

    def suggest(self, signal, modality, *, top=5):
        return [
            _Sug(
                BehaviorRef.builtin(modality, 140 - i),
                1.0 - 0.1 * i,
                Explanation(
                    BehaviorRef.builtin(modality, 3),
                    0.9,
                    "you chose" if i == 0 else "finalized by bo",
                ),
            )
            for i in range(top)
        ]


def wait_ready(services, user, signal, modality):
    end = time.monotonic() + 10
    while not services.learning_ready(user, signal, modality):
        assert time.monotonic() < end
        time.sleep(0.02)


def test_learning_off_says_what_suggestions_need(fake_services):
    s = ClientSession(fake_services)
    s.select_user("ann")
    result = s.suggestions(Modality.VISUAL)
    assert isinstance(result, str) and "learning" in result


def test_order_queries_and_suggestions_once_the_model_is_warm(fake_services):
    fake_services.learning = True
    fake_services._suggester_factory = FakeSuggester
    fake_services.explore_wait_s = 0.0  # do not wait for the warm-up: see the next test
    s = ClientSession(fake_services, player=fake_services.make_player([]))
    s.select_user("ann")
    first = s.search(Modality.KINETIC, "")
    assert first.refs[0].id == 0  # relevance order while the model warms up
    msg = s.suggestions(Modality.KINETIC)
    assert isinstance(msg, str) and "Preparing" in msg
    wait_ready(fake_services, "ann", Signal.IDLE, Modality.KINETIC)
    again = s.search(Modality.KINETIC, "")
    assert [r.id for r in again.refs] == sorted((r.id for r in first.refs), reverse=True)
    q = s.new_quick_choice(Modality.KINETIC)
    assert [r.id for r in q.refs] == [7, 8, 9]
    sugg = s.suggestions(Modality.KINETIC)
    assert not isinstance(sugg, str)
    assert [x.ref.id for x in sugg] == [140, 139, 138, 137, 136]
    assert sugg[0].why == "resembles “chirp 3” that you chose"
    assert sugg[1].why == "resembles “chirp 3”, finalized by bo"
    assert s.suggested is not None and s.suggested.presented_id is not None
    s.try_option(sugg[1].ref, context="suggestions")
    rows = [p for p in fake_services.store.presented_sets(user="ann") if p.context == "suggestions"]
    assert [r.id for r in rows[-1].explored] == [139]


def test_the_first_explore_list_waits_for_the_ordering(fake_services):
    """A fresh install's ordering is ready in seconds: the first list already uses it."""
    fake_services.learning = True
    fake_services._suggester_factory = FakeSuggester
    s = ClientSession(fake_services, player=fake_services.make_player([]))
    s.select_user("ann")
    first = s.search(Modality.KINETIC, "")
    ids = [r.id for r in first.refs]
    assert ids == sorted(ids, reverse=True) and len(ids) == 100


def test_first_features_are_computed_outside_the_learning_lock(fake_services):
    """A minute of feature preparation for one modality must not hold up the others."""
    import threading

    import numpy as np

    from kuri_customizer.learning.preference.suggest import Suggester

    started, release = threading.Event(), threading.Event()
    refs = [BehaviorRef.builtin(Modality.AUDITORY, i) for i in range(100)]
    feats = np.random.default_rng(0).standard_normal((100, 4))

    def slow_features(modality, signal):
        started.set()
        assert release.wait(10)  # "training the autoencoder"
        return refs, feats

    fake_services.learning = True
    fake_services._suggester_factory = lambda user: Suggester(
        fake_services.store, slow_features, user=user, seed=0, n_particles=64
    )
    s = ClientSession(fake_services)
    s.select_user("ann")
    assert isinstance(s.suggestions(Modality.AUDITORY), str)  # schedules the warm-up
    assert started.wait(10)
    # while the features are being prepared the lock is free for everything else
    assert fake_services._learn_lock.acquire(timeout=1.0)
    fake_services._learn_lock.release()
    release.set()
    wait_ready(fake_services, "ann", Signal.IDLE, Modality.AUDITORY)
    assert not isinstance(s.suggestions(Modality.AUDITORY), str)


def test_a_page_action_leaves_a_second_tempering_round_to_the_learning_thread(fake_services):
    """An answer's update that tempers in several rounds runs one resample-move while the
    page waits (inside ``learning_batch``: the suggestions it shows read the interim
    posterior); the rest runs on the learning thread after the action, and then the
    posterior is the one an undeferred update gives."""
    import threading

    import numpy as np

    from kuri_customizer.learning.preference.suggest import Suggester

    rng = np.random.default_rng(0)
    refs = [BehaviorRef.builtin(Modality.AUDITORY, i) for i in range(100)]
    feats = rng.standard_normal((100, 8))
    settled_on: list[str] = []

    class Watched(Suggester):
        def settle(self) -> int:
            settled_on.append(threading.current_thread().name)
            return super().settle()

    def make(user: str) -> Suggester:
        return Watched(fake_services.store, lambda m, s: (refs, feats), user=user, n_particles=256)

    fake_services.learning = True
    fake_services._suggester_factory = make
    user = fake_services.user("ann")
    assert isinstance(fake_services.suggestions(user, Signal.IDLE, Modality.AUDITORY), str)
    wait_ready(fake_services, user, Signal.IDLE, Modality.AUDITORY)
    # forty answers at once against the prior: an update that tempers in several rounds
    w = rng.standard_normal(8)
    for _ in range(40):
        idx = rng.choice(100, 3, replace=False)
        best = refs[int(idx[np.argmax(feats[idx] @ w)])]
        fake_services.log_query_answer(
            user, Signal.IDLE, Modality.AUDITORY, [refs[i] for i in idx], best
        )
    suggester = fake_services._suggester(user)
    assert isinstance(suggester, Watched)
    with fake_services.learning_batch(user):
        shown = fake_services.suggestions(user, Signal.IDLE, Modality.AUDITORY)
        model = suggester._states[Signal.IDLE, Modality.AUDITORY].model
        assert model.pending and model.n_resamples == 1  # the page waited for one move only
    assert not isinstance(shown, str) and len(shown) == 5
    end = time.monotonic() + 10
    while model.pending:
        assert time.monotonic() < end, "the learning thread never settled the update"
        time.sleep(0.02)
    assert settled_on and settled_on[0].startswith("kuri-learn")
    undeferred = Suggester(
        fake_services.store, lambda m, s: (refs, feats), user=user, n_particles=256
    ).model(Signal.IDLE, Modality.AUDITORY)
    assert undeferred.n_resamples == model.n_resamples >= 2
    assert np.array_equal(undeferred.samples, model.samples)
