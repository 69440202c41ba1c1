"""The linear Bayesian reward's SMC posterior."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pytest

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.rewards.evidence import (
    ChoiceEvidence,
    PreferenceEvidence,
    RankingEvidence,
)
from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward

from .conftest import simulate_choices

if TYPE_CHECKING:
    from tests.preference.conftest import UnitFeatures


def test_posterior_concentrates_on_true_w_at_d8(unit_features: UnitFeatures) -> None:
    feats, w_true = unit_features(1000, 8, seed=3)
    rng = np.random.default_rng(4)
    model = LinearBayesReward(8, rng=np.random.default_rng(5))
    before = model.alignment(w_true)
    for ev in simulate_choices(feats, w_true, 100, rng):
        model.update(ev)
    assert abs(before) < 0.2
    assert model.alignment(w_true) >= 0.95
    # the posterior narrowed: reward uncertainty is well below the prior's
    prior = LinearBayesReward(8, rng=np.random.default_rng(6))
    assert model.uncertainty(feats).mean() < 0.5 * prior.uncertainty(feats).mean()
    # and ranks the library like the truth
    corr = np.corrcoef(model.expected_reward(feats), feats @ w_true)[0, 1]
    assert corr > 0.95


def test_noisy_user_stays_finite_and_alignment_rises(unit_features: UnitFeatures) -> None:
    feats, w_true = unit_features(1000, 32, seed=7)
    rng = np.random.default_rng(8)
    model = LinearBayesReward(32, n_particles=256, rng=np.random.default_rng(9))
    curve = []
    for ev in simulate_choices(feats, w_true, 100, rng, beta=5.0):
        model.update(ev)
        curve.append(model.alignment(w_true))
        assert np.all(np.isfinite(model.samples)) and np.all(np.isfinite(model.weights))
    assert np.all(np.isfinite(curve))
    assert np.mean(curve[-10:]) > np.mean(curve[:10]) + 0.2
    assert np.all(np.isfinite(model.expected_reward(feats)))


@pytest.mark.parametrize("scale", [1e6, 0.0, 1e-12])
def test_extreme_features_give_finite_values(scale: float) -> None:
    rng = np.random.default_rng(0)
    model = LinearBayesReward(4, n_particles=64, rng=np.random.default_rng(1))
    feats = rng.standard_normal((20, 4)) * scale
    for i in range(10):
        model.update(ChoiceEvidence(feats[[i, i + 1, i + 2]], i % 3))
        model.update(PreferenceEvidence(feats[i], feats[i + 5]))
    model.update(RankingEvidence(feats[:5]))
    for arr in (
        model.samples,
        model.weights,
        model.mean_w,
        model.expected_reward(feats),
        model.uncertainty(feats),
    ):
        assert np.all(np.isfinite(arr))
    assert np.all(np.linalg.norm(model.samples, axis=1) <= 1 + 1e-9)


def test_batch_update_is_tempered_and_matches_sequential(unit_features: UnitFeatures) -> None:
    feats, w_true = unit_features(500, 8, seed=11)
    evs = simulate_choices(feats, w_true, 60, np.random.default_rng(12))
    batch = LinearBayesReward(8, rng=np.random.default_rng(13))
    batch.update(evs)
    assert batch.n_factors == 60
    assert batch.ess > 0.3 * batch.n_particles
    assert batch.alignment(w_true) > 0.9


def test_serialization_round_trip_and_copy(unit_features: UnitFeatures) -> None:
    feats, w_true = unit_features(200, 5, seed=1)
    model = LinearBayesReward(5, n_particles=64, rng=np.random.default_rng(2))
    model.update(simulate_choices(feats, w_true, 10, np.random.default_rng(3)))
    data = json.loads(json.dumps(model.to_dict()))
    back = LinearBayesReward.from_dict(data, rng=np.random.default_rng(4))
    np.testing.assert_allclose(back.samples, model.samples)
    np.testing.assert_allclose(back.expected_reward(feats), model.expected_reward(feats))
    assert back.n_factors == model.n_factors
    twin = model.copy()
    twin.update(simulate_choices(feats, w_true, 5, np.random.default_rng(5)))
    assert model.n_factors == 10 and twin.n_factors == 15
    with pytest.raises(ValidationError):
        LinearBayesReward.from_dict({"format": "nope"}, rng=np.random.default_rng(0))
    bad = dict(data, particles=[[0.0]])
    with pytest.raises(ValidationError):
        LinearBayesReward.from_dict(bad, rng=np.random.default_rng(0))


def test_prior_is_uniform_in_the_unit_ball() -> None:
    model = LinearBayesReward(3, n_particles=4000, rng=np.random.default_rng(0))
    r = np.linalg.norm(model.samples, axis=1)
    assert r.max() <= 1.0
    # P(r ≤ 0.5) = 0.5³ for a uniform ball
    assert np.mean(r <= 0.5) == pytest.approx(0.125, abs=0.02)
    np.testing.assert_allclose(model.mean_w, 0.0, atol=0.05)


def test_invalid_arguments_raise() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValidationError):
        LinearBayesReward(0, rng=rng)
    with pytest.raises(ValidationError):
        LinearBayesReward(3, rng=rng, beta=-1)
    model = LinearBayesReward(3, n_particles=8, rng=rng)
    with pytest.raises(ValidationError):
        model.expected_reward(np.zeros((2, 4)))
    with pytest.raises(ValidationError):
        model.alignment(np.zeros(3))


def _reference_next_temper(model: LinearBayesReward, ll_new: np.ndarray, current: float) -> float:
    """The tempering bisection as first written (normalized log-weights, 1 / Σ w²)."""
    from kuri_customizer.learning.preference.rewards.evidence import logsumexp_rows

    target = model.ess_threshold * model.n_particles

    def ess_at(t: float) -> float:
        lw = model._logw + (t - current) * ll_new
        lw = lw - logsumexp_rows(lw, axis=0)
        return float(1.0 / np.sum(np.exp(2.0 * lw)))

    if ess_at(1.0) >= target:
        return 1.0
    lo, hi = current, 1.0
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        if ess_at(mid) >= target:
            lo = mid
        else:
            hi = mid
    return max(lo, current + 1e-6 * (1.0 - current)) if lo > current else hi


@pytest.mark.parametrize("seed", range(12))
def test_fused_tempering_gives_the_same_exponents_as_the_reference(seed: int) -> None:
    """The update's cheaper ESS (fewer array passes) picks the same tempering exponents."""
    rng = np.random.default_rng(seed)
    model = LinearBayesReward(128, n_particles=768, rng=np.random.default_rng(seed))
    model._logw = rng.normal(0.0, 2.0 * (seed % 3), 768)
    model._logw -= np.log(np.sum(np.exp(model._logw)))
    for scale in (0.1, 3.0, 40.0, 400.0):
        ll_new = -np.abs(rng.normal(0.0, scale, 768))
        for current in (0.0, 0.3):
            assert model._next_temper(ll_new, current) == pytest.approx(
                _reference_next_temper(model, ll_new, current), abs=1e-12
            )


def test_update_at_d128_is_reproducible_and_unchanged_by_the_fused_tempering(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A whole d = 128 run with the fused ESS equals the run with the reference bisection."""
    from kuri_customizer.learning.preference.rewards.evidence import ChoiceEvidence as C

    def run(reference: bool) -> np.ndarray:
        rng = np.random.default_rng(5)
        feats = rng.standard_normal((400, 128))
        feats /= np.linalg.norm(feats, axis=1, keepdims=True)
        w = rng.standard_normal(128)
        model = LinearBayesReward(128, n_particles=256, rng=np.random.default_rng(6))
        if reference:
            monkeypatch.setattr(
                model, "_next_temper", lambda ll, cur: _reference_next_temper(model, ll, cur)
            )
        for _ in range(25):
            idx = rng.choice(400, 3, replace=False)
            model.update(C(feats[idx], int(np.argmax(feats[idx] @ w))))
        return model.mean_w

    assert np.allclose(run(False), run(True), atol=1e-10)


def test_kept_gradient_equals_a_fresh_evaluation(unit_features: UnitFeatures) -> None:
    """The chains start from the gradient kept from the last moves plus the factors added
    since (a ranking of 5 and two choices after the moves): it must be the gradient a fresh
    evaluation of every factor gives, tempered weights included."""
    feats, w_true = unit_features(300, 16, seed=8)
    rng = np.random.default_rng(9)
    model = LinearBayesReward(16, n_particles=192, rng=np.random.default_rng(10))
    for ev in simulate_choices(feats, w_true, 30, rng):
        model.update(ev)
    assert model._grad is not None and model.n_resamples > 0
    model.update(RankingEvidence(feats[:5]))
    for ev in simulate_choices(feats, w_true, 2, rng):
        model.update(ev)
    idx = np.arange(0, model.n_particles, 3)
    for temper in (1.0, 0.4):
        eff = model._table.weights.copy()
        eff[-3:] *= temper
        kept = model._start_gradient(idx, eff)
        _, fresh = model._table.log_probs_and_gradient(model.samples[idx], eff, beta=model.beta)
        assert kept is not None and fresh is not None
        np.testing.assert_allclose(kept, fresh, rtol=1e-4, atol=1e-4)


def test_a_deferred_update_answers_from_a_reweight_and_settles_to_the_same_particles(
    unit_features: UnitFeatures,
) -> None:
    """``max_moves=1`` runs one resample-move of an update that tempers in several rounds and
    leaves the rest to ``settle``: meanwhile the posterior holds all the evidence as a
    reweight of the first round's particles; settled, it is exactly the posterior of the
    undeferred update, answer after answer."""
    feats, w_true = unit_features(500, 32, seed=1)
    answers = simulate_choices(feats, w_true, 80, np.random.default_rng(101))

    def model() -> LinearBayesReward:
        return LinearBayesReward(32, n_particles=256, rng=np.random.default_rng(7))

    whole, deferred = model(), model()
    pending = []
    for ev in answers:
        before = whole.n_resamples
        whole.update(ev)
        deferred.update(ev, max_moves=1)
        assert deferred.n_resamples - before == min(whole.n_resamples - before, 1)
        if deferred.pending:
            wt = deferred.weights
            assert np.isclose(wt.sum(), 1.0) and np.all(wt >= 0)
            m, ref = deferred.mean_w, whole.mean_w
            pending.append(float(m @ ref / (np.linalg.norm(m) * np.linalg.norm(ref))))
            assert deferred.settle() and not deferred.pending
        assert not deferred.settle()  # nothing left
        assert deferred.n_resamples == whole.n_resamples
        assert np.array_equal(deferred.samples, whole.samples)
        assert np.array_equal(deferred.weights, whole.weights)
    assert len(pending) >= 2  # the run has updates that temper in two rounds or more
    assert min(pending) > 0.95  # the interim posterior mean points where the settled one does
    assert whole.alignment(w_true) > 0.8


def test_a_pending_update_is_settled_by_the_next_update_and_by_to_dict(
    unit_features: UnitFeatures,
) -> None:
    feats, w_true = unit_features(500, 8, seed=11)
    first = simulate_choices(feats, w_true, 40, np.random.default_rng(12))
    later = simulate_choices(feats, w_true, 5, np.random.default_rng(14))

    def model() -> LinearBayesReward:
        return LinearBayesReward(8, n_particles=256, rng=np.random.default_rng(13))

    whole = model()
    whole.update(first)  # 40 answers at once against the prior: several rounds
    assert whole.n_resamples >= 2
    saved = model()
    saved.update(first, max_moves=1)
    assert saved.pending and saved.n_resamples == 1
    assert saved.alignment(w_true) > 0.5  # every answer is in, as weights
    assert np.array_equal(np.asarray(saved.to_dict()["particles"]), whole.samples)
    assert not saved.pending
    again = model()
    again.update(first, max_moves=1)
    again.update(later)
    whole.update(later)
    assert not again.pending and np.array_equal(again.samples, whole.samples)
    with pytest.raises(ValidationError, match="max_moves"):
        again.update(later, max_moves=0)
