"""The samplers behind the linear reward: the Gaussian map of the ball and MALA moves."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from kuri_customizer.learning.preference.rewards.evidence import (
    ChoiceEvidence,
    FactorTable,
    factors_of,
    logsumexp_rows,
)
from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward
from kuri_customizer.learning.preference.rewards.mcmc import (
    _target_v,
    ball_from_gaussian,
    gaussian_from_ball,
    gold_standard_alignment,
    integrated_autocorr_time,
    sample_unit_ball,
)

from .conftest import simulate_choices

if TYPE_CHECKING:
    from tests.preference.conftest import UnitFeatures


@pytest.mark.parametrize("d", [2, 8, 128])
def test_gaussian_map_is_uniform_on_the_ball_and_invertible(d: int) -> None:
    rng = np.random.default_rng(d)
    v = rng.standard_normal((20000, d))
    w, r, _ = ball_from_gaussian(v)
    assert np.all(r < 1.0)
    # r^d is uniform on (0, 1) for a uniform ball
    assert np.mean(r**d) == pytest.approx(0.5, abs=0.01)
    assert np.mean(r**d < 0.25) == pytest.approx(0.25, abs=0.015)
    np.testing.assert_allclose(gaussian_from_ball(w[:50]), v[:50], rtol=1e-6, atol=1e-6)


def test_gradient_in_gaussian_coordinates_matches_finite_differences() -> None:
    rng = np.random.default_rng(0)
    d = 6
    table = FactorTable(d)
    table.extend(factors_of([ChoiceEvidence(rng.standard_normal((3, d)), i % 3) for i in range(6)]))
    v = rng.standard_normal((3, d)) * 1.3
    eff = table.weights
    _, _, _, g, _ = _target_v(v, table, eff, 3.0, fast=False)
    num = np.zeros_like(v)
    for j in range(d):
        e = np.zeros(d)
        e[j] = 1e-6
        num[:, j] = (
            _target_v(v + e, table, eff, 3.0, fast=False)[2]
            - _target_v(v - e, table, eff, 3.0, fast=False)[2]
        ) / 2e-6
    np.testing.assert_allclose(g, num, atol=1e-5)


@pytest.mark.parametrize("chain_length", [1, 8, 7])  # classic; waste-free; 7 ∤ 1000 (truncated)
def test_smc_posterior_matches_exact_importance_sampling_in_low_dimension(
    unit_features: UnitFeatures, chain_length: int
) -> None:
    feats, w_true = unit_features(300, 3, seed=2)
    evs = simulate_choices(feats, w_true, 25, np.random.default_rng(3), beta=20.0)
    model = LinearBayesReward(
        3, n_particles=1000, rng=np.random.default_rng(4), chain_length=chain_length
    )
    for ev in evs:
        model.update(ev)
    # in 3-d, 200k prior samples weighted by the likelihood are an accurate reference
    table = FactorTable(3)
    table.extend(factors_of(evs))
    w = sample_unit_ball(200_000, 3, np.random.default_rng(5))
    ll = table.log_likelihood(w, beta=model.beta)
    wt = np.exp(ll - logsumexp_rows(ll, axis=0))
    exact_mean = wt @ w
    np.testing.assert_allclose(model.mean_w, exact_mean, atol=0.04)
    exact_cos = float(wt @ ((w @ w_true) / np.linalg.norm(w, axis=1)))
    assert model.alignment(w_true) == pytest.approx(exact_cos, abs=0.03)
    # the spread too: neither collapsed nor over-dispersed
    exact_var = float(wt @ np.sum((w - exact_mean) ** 2, axis=1))
    assert np.trace(model.cov_w) == pytest.approx(exact_var, rel=0.12)
    assert model.n_resamples > 0 and model.samples.shape == (1000, 3)


def test_gold_standard_reports_effective_samples(unit_features: UnitFeatures) -> None:
    feats, w_true = unit_features(300, 4, seed=6)
    table = FactorTable(4)
    table.extend(factors_of(simulate_choices(feats, w_true, 20, np.random.default_rng(7))))
    g = gold_standard_alignment(
        table,
        w_true,
        beta=20.0,
        rng=np.random.default_rng(8),
        n_chains=200,
        burn_in=50,
        n_steps=100,
    )
    assert 0.5 < g.alignment <= 1.0
    assert g.tau >= 1.0 and g.effective_samples <= 200 * 100
    assert 0.2 < g.accept_rate < 0.95


def test_autocorrelation_time_of_white_noise_is_about_one() -> None:
    x = np.random.default_rng(0).standard_normal((2000, 8))
    assert integrated_autocorr_time(x) == pytest.approx(1.0, abs=0.3)
    # an AR(1) chain with coefficient .9 has τ = (1 + .9) / (1 − .9) = 19
    rng = np.random.default_rng(1)
    y = np.zeros((20000, 4))
    for t in range(1, 20000):
        y[t] = 0.9 * y[t - 1] + rng.standard_normal(4)
    assert integrated_autocorr_time(y) == pytest.approx(19.0, rel=0.25)
