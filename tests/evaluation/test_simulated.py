"""Simulated users: their choices follow their model; populations are reproducible."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy import stats

from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation.simulated import (
    PopulationModel,
    SimulatedUser,
    simulate_population,
    simulate_rankings,
)
from kuri_customizer.names import Modality, Signal


def _attributes(n: int = 200, a: int = 12, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 2, (n, a)).astype(float)


def _user(seed: int = 0, **model: float) -> SimulatedUser:
    A = _attributes()
    world = PopulationModel.create(A.shape[1], seed=42, **model)
    return SimulatedUser(A, signal=Signal.IDLE, rng=np.random.default_rng(seed), model=world)


def test_utility_is_library_standardized() -> None:
    user = _user()
    u = user.utility(np.arange(200))
    assert u.shape == (200,)
    assert abs(u.mean()) < 1e-9 and abs(u.std() - 1.0) < 1e-9


def test_choice_probabilities_are_the_softmax_with_a_none_option() -> None:
    user = _user()
    opts = [3, 17, 42]
    p = user.choice_probabilities(opts)
    u = np.append(user.utility(opts), user.none_utility) / user.model.temperature_choice
    expected = np.exp(u) / np.exp(u).sum()
    np.testing.assert_allclose(p, expected, rtol=1e-12)
    assert p.sum() == pytest.approx(1.0)


def test_choice_frequencies_match_the_model_chi_square() -> None:
    user = _user(temperature_choice=1.0)
    opts = [3, 17, 42]
    p = user.choice_probabilities(opts)
    rng = np.random.default_rng(7)
    n = 4000
    counts = np.zeros(4)
    for _ in range(n):
        c = user.choose(opts, rng)
        counts[3 if c is None else c] += 1
    chi2 = stats.chisquare(counts, f_exp=p * n)
    assert chi2.pvalue > 0.001, (counts, p * n)


def test_none_of_these_when_all_options_are_bad() -> None:
    user = _user(temperature_choice=0.05)
    order = np.argsort(user.utility(np.arange(200)))
    worst = order[:3]
    rng = np.random.default_rng(1)
    answers = [user.choose(worst, rng) for _ in range(50)]
    assert answers.count(None) >= 45


def test_rank_pairwise_frequency_is_bradley_terry() -> None:
    # For two items Plackett-Luce is exactly Bradley-Terry: P(b over a) = sigmoid((u_b - u_a)/T).
    user = _user(temperature_rank=1.0)
    a, b = 5, 9
    u = user.utility([a, b])
    expected = 1.0 / (1.0 + np.exp(-(u[1] - u[0])))
    rng = np.random.default_rng(3)
    n = 4000
    wins = sum(int(user.rank([a, b], rng)[-1] == b) for _ in range(n))
    assert abs(wins / n - expected) < 4 * np.sqrt(expected * (1 - expected) / n)


def test_explore_prefers_liked_items() -> None:
    user = _user()
    rng = np.random.default_rng(5)
    shown = np.arange(100)
    u = user.utility(shown)
    tried = np.concatenate([user.explore(shown, rng) for _ in range(300)])
    assert set(tried) <= set(shown)
    assert u[tried].mean() > u.mean() + 0.5


def test_explore_tries_at_least_one_and_never_more_than_shown() -> None:
    user = _user()
    rng = np.random.default_rng(2)
    for size in (1, 2, 3, 100):
        tried = user.explore(np.arange(size), rng)
        assert 1 <= len(tried) <= size
        assert len(set(tried.tolist())) == len(tried)


def test_population_is_seeded_and_seeds_differ() -> None:
    A = _attributes()
    world = PopulationModel.create(A.shape[1], seed=0)
    kw: dict[str, Any] = dict(model=world, n_users=3, signals=[Signal.IDLE, Signal.SEARCHING])
    p1 = simulate_population(A, range(200), Modality.KINETIC, seed=1, **kw)
    p2 = simulate_population(A, range(200), Modality.KINETIC, seed=1, **kw)
    p3 = simulate_population(A, range(200), Modality.KINETIC, seed=2, **kw)
    assert p1.sets == p2.sets and p1.queries == p2.queries
    assert p1.sets != p3.sets
    assert not np.allclose(p1.users[0].weights, p3.users[0].weights)
    assert len(p1.users) == 6
    for s in p1.sets:
        assert s.explored and not set(s.explored) & set(s.ignored)
        assert len(s.explored) + len(s.ignored) <= 100
    times = [s.time for s in p1.sets if s.pid == 1]
    assert times == sorted(times)


def test_population_structure_users_of_a_signal_agree_more() -> None:
    A = _attributes(a=30)
    world = PopulationModel.create(A.shape[1], seed=0, individual_scale=0.3)
    pop = simulate_population(A, range(200), Modality.KINETIC, model=world, n_users=6, seed=3)
    w = {s: [u.weights for u in pop.users if u.signal is s] for s in Signal}
    within = np.mean(
        [np.corrcoef(x, y)[0, 1] for x in w[Signal.IDLE] for y in w[Signal.IDLE] if x is not y]
    )
    across = np.mean([np.corrcoef(x, y)[0, 1] for x in w[Signal.IDLE] for y in w[Signal.HAS_ITEM]])
    assert within > across


def test_rankings_follow_the_study_protocol() -> None:
    A = _attributes()
    world = PopulationModel.create(A.shape[1], seed=0)
    users = [
        SimulatedUser(A, signal="idle", rng=np.random.default_rng(i), model=world) for i in range(4)
    ]
    for r in simulate_rankings(users, n_items=200, seed=0):
        assert len(r.trials) == 10 and all(len(set(t)) == 5 for t in r.trials)
        assert {t[-1] for t in r.trials[:4]} <= set(r.trials[4])
        assert {t[-1] for t in r.trials[5:9]} | {r.trials[4][-1]} <= set(r.trials[9])
        assert r.favorite == r.trials[9][-1]


def test_bad_input_is_a_kuri_error() -> None:
    with pytest.raises(KuriError, match="attributes"):
        SimulatedUser(np.zeros((1, 3)), signal="idle", rng=np.random.default_rng(0))
    with pytest.raises(KuriError, match="ids"):
        simulate_population(
            _attributes(),
            range(5),
            Modality.VISUAL,
            model=PopulationModel.create(12, seed=0),
            n_users=1,
            seed=0,
        )
