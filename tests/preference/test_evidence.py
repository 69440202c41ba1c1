"""Properties of the evidence vocabulary and the vectorized choice likelihood."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.rewards.evidence import (
    ChoiceEvidence,
    ChoiceFactor,
    ExplorationEvidence,
    FactorTable,
    PreferenceEvidence,
    RankingEvidence,
    choice_log_probs,
    choice_probs,
    factors_of,
)

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, st.tuples(st.integers(1, 4), st.integers(2, 6)), elements=finite),
    st.floats(0.01, 100),
)
def test_choice_probabilities_sum_to_one(rewards: np.ndarray, beta: float) -> None:
    p = choice_probs(rewards, beta=beta)
    assert np.all(np.isfinite(p))
    assert np.all(p >= 0)
    np.testing.assert_allclose(p.sum(axis=-1), 1.0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(finite, finite, st.floats(0.01, 100))
def test_swapping_a_pair_gives_one_minus_p(a: float, b: float, beta: float) -> None:
    p_ab = choice_probs(np.array([a, b]), beta=beta)[0]
    p_ba = choice_probs(np.array([b, a]), beta=beta)[0]
    assert p_ab + p_ba == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, (3, 5), elements=st.floats(-1e6, 1e6)),
    arrays(np.float64, (4, 5), elements=st.floats(-1, 1)),
    st.sampled_from([0, 1, 2, None]),
)
def test_factor_table_matches_naive_softmax_and_is_finite(
    opts: np.ndarray, w: np.ndarray, chosen: int | None
) -> None:
    table = FactorTable(5)
    table.extend(factors_of(ChoiceEvidence(opts, chosen)))
    lp = table.factor_log_probs(w, beta=3.0)
    rows = np.vstack([opts, -opts.mean(axis=0)])
    expect = choice_log_probs(w @ rows.T, beta=3.0)[:, 3 if chosen is None else chosen]
    assert np.all(np.isfinite(lp))
    assert np.all(lp <= 0)
    np.testing.assert_allclose(lp[:, 0], expect, rtol=1e-9, atol=1e-6)


def test_zero_features_give_uniform_choice() -> None:
    table = FactorTable(4)
    table.extend(factors_of(ChoiceEvidence(np.zeros((3, 4)), 1)))
    lp = table.factor_log_probs(np.ones((2, 4)) * 0.5, beta=50.0)
    np.testing.assert_allclose(lp, np.log(1 / 4))


def test_none_option_scores_minus_mean_of_options() -> None:
    opts = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, 1.0]])
    (f,) = ChoiceEvidence(opts, None).factors()
    assert f.chosen == 3
    np.testing.assert_allclose(f.options[3], -opts.mean(axis=0))
    (g,) = ChoiceEvidence(opts, 2, none_option=False).factors()
    assert g.options.shape == (3, 2) and g.chosen == 2


def test_ranking_as_pairs_or_plackett_luce() -> None:
    items = np.arange(10.0).reshape(5, 2)
    pairs = RankingEvidence(items, mode="pairs").factors()
    assert len(pairs) == 10
    assert all(f.chosen == 0 for f in pairs)
    # every pair puts the later (better) item first
    assert all(f.options[0, 0] > f.options[1, 0] for f in pairs)
    pl = RankingEvidence(items).factors()
    assert [f.options.shape[0] for f in pl] == [5, 4, 3, 2]
    np.testing.assert_allclose(pl[0].options[0], items[-1])


def test_plackett_luce_probabilities_of_all_orders_sum_to_one() -> None:
    from itertools import permutations

    rng = np.random.default_rng(0)
    items = rng.standard_normal((4, 3))
    w = rng.standard_normal((1, 3))
    total = 0.0
    for perm in permutations(range(4)):
        table = FactorTable(3)
        table.extend(RankingEvidence(items[list(perm)]).factors())
        total += float(np.exp(table.log_likelihood(w, beta=2.0))[0])
    assert total == pytest.approx(1.0, abs=1e-9)


def test_exploration_is_weighted_and_off_at_zero() -> None:
    tried = np.ones(3)
    ign = np.zeros((4, 3))
    (f,) = ExplorationEvidence(tried, ign, weight=0.2).factors()
    assert f.weight == 0.2 and f.options.shape == (5, 3)
    assert ExplorationEvidence(tried, ign, weight=0.0).factors() == []
    assert ExplorationEvidence(tried, np.zeros((0, 3))).factors() == []


@pytest.mark.parametrize("fast", [False, True])
@pytest.mark.parametrize("groups", ["one option count", "several option counts"])
def test_gradient_matches_finite_differences(groups: str, fast: bool) -> None:
    rng = np.random.default_rng(1)
    table = FactorTable(6)
    table.extend(factors_of([ChoiceEvidence(rng.standard_normal((3, 6)), i % 3) for i in range(5)]))
    if groups == "several option counts":
        table.extend(RankingEvidence(rng.standard_normal((5, 6))).factors())
    eff = rng.random(table.n_factors)
    w = rng.standard_normal((3, 6)) * 0.3
    lp, g = table.log_probs_and_gradient(w, eff, beta=4.0, fast=fast)
    assert g is not None and g.dtype == np.float64 and lp.dtype == np.float64
    # the float32 path (fast) agrees with float64 to float32's resolution
    np.testing.assert_allclose(
        lp, table.factor_log_probs(w, beta=4.0), atol=1e-5 if fast else 1e-12
    )
    num = np.zeros_like(w)
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1e-6
        hi = table.factor_log_probs(w + e, beta=4.0) @ eff
        lo = table.factor_log_probs(w - e, beta=4.0) @ eff
        num[:, j] = (hi - lo) / 2e-6
    np.testing.assert_allclose(g, num, atol=1e-4 if fast else 1e-5)


@pytest.mark.parametrize(
    "bad",
    [
        lambda: ChoiceEvidence(np.zeros((3, 2)), 3).factors(),
        lambda: ChoiceEvidence(np.zeros((3, 2)), None, none_option=False).factors(),
        lambda: ChoiceEvidence(np.array([[np.nan, 1.0]]), 0).factors(),
        lambda: PreferenceEvidence(np.zeros(2), np.zeros(3)).factors(),
        lambda: RankingEvidence(np.zeros((1, 2))).factors(),
        lambda: RankingEvidence(np.zeros((3, 2)), mode="borda").factors(),  # type: ignore[arg-type]
        lambda: FactorTable(3).extend([ChoiceFactor(np.zeros((2, 4)), 0)]),
        lambda: factors_of(["not evidence"]),  # type: ignore[list-item]
    ],
)
def test_bad_evidence_raises_validation_error(bad) -> None:
    with pytest.raises(ValidationError):
        bad()
