"""Active query selection by expected information gain."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.queries import (
    exhaustive_query,
    information_gain,
    search_query,
    select_query,
)
from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward

from .conftest import simulate_choices

if TYPE_CHECKING:
    from tests.preference.conftest import UnitFeatures


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (3, 16, 3), elements=st.floats(-1e6, 1e6)))
def test_information_gain_is_finite_and_bounded(u: np.ndarray) -> None:
    ig = information_gain(u)
    assert np.all(np.isfinite(ig))
    assert np.all(ig >= 0)
    assert np.all(ig <= np.log(4) + 1e-9)  # at most the entropy of a 4-way answer


def test_identical_draws_carry_no_information() -> None:
    u = np.tile(np.array([1.0, 2.0, 3.0]), (1, 10, 1))
    assert information_gain(u)[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("d", [4, 16])
def test_search_reaches_90_percent_of_exhaustive_optimum(
    seed: int, d: int, unit_features: UnitFeatures
) -> None:
    feats, w_true = unit_features(300, d, seed=seed)
    model = LinearBayesReward(d, n_particles=256, rng=np.random.default_rng(seed + 10))
    model.update(simulate_choices(feats, w_true, 5, np.random.default_rng(seed + 20)))
    pool = feats[:24]
    u = model.reward_samples(pool, n=64)
    _, best = exhaustive_query(u, k=3)
    found = search_query(u, k=3, rng=np.random.default_rng(seed))
    ig = information_gain(u.T[found].T[None])[0]
    assert len(set(found.tolist())) == 3
    assert ig >= 0.9 * best


def test_select_query_draws_distinct_items_from_the_library(unit_features: UnitFeatures) -> None:
    feats, w_true = unit_features(2000, 8, seed=5)
    model = LinearBayesReward(8, n_particles=128, rng=np.random.default_rng(6))
    model.update(simulate_choices(feats, w_true, 10, np.random.default_rng(7)))
    excl = np.arange(100)
    q = select_query(model, feats, rng=np.random.default_rng(8), exclude=excl)
    assert q.shape == (3,) and len(set(q.tolist())) == 3
    assert np.all(q >= 100) and np.all(q < 2000)
    # an informative query beats random triples on average
    u = model.reward_samples(feats, n=64)
    rand = np.stack([np.random.default_rng(i).choice(2000, 3, replace=False) for i in range(200)])
    ig_rand = information_gain(u.T[rand].transpose(0, 2, 1)).mean()
    assert information_gain(u.T[q].T[None])[0] > 1.5 * ig_rand
    with pytest.raises(ValidationError):
        select_query(model, feats[:2], rng=np.random.default_rng(0))


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, (40, 16), elements=st.floats(-150, 150)), st.booleans())
def test_fast_pool_information_gain_equals_log_space_formula(u: np.ndarray, none: bool) -> None:
    from kuri_customizer.learning.preference.queries import _Pool

    sets = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 39], [10, 20, 30]])
    fast = _Pool(u, 3).ig([sets[:, 0], sets[:, 1], sets[:, 2]], none_option=none)
    exact = information_gain(u[sets].transpose(0, 2, 1), none_option=none)
    np.testing.assert_allclose(fast, exact, atol=1e-9)
