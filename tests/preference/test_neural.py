"""The neural Bradley–Terry reward ensemble."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.rewards.evidence import (
    ChoiceEvidence,
    PreferenceEvidence,
    RankingEvidence,
)
from kuri_customizer.learning.preference.rewards.neural import NeuralReward


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def _pairs(
    feats: np.ndarray, w: np.ndarray, n: int, rng: np.random.Generator
) -> list[PreferenceEvidence]:
    out = []
    for _ in range(n):
        i, j = rng.choice(feats.shape[0], 2, replace=False)
        a, b = (i, j) if feats[i] @ w > feats[j] @ w else (j, i)
        out.append(PreferenceEvidence(feats[a], feats[b]))
    return out


def test_learns_held_out_preferences_and_reports_uncertainty() -> None:
    rng = np.random.default_rng(0)
    feats = rng.standard_normal((400, 8))
    w = rng.standard_normal(8)
    model = NeuralReward(8, seed=1, n_members=3, epochs=30, hidden=64)
    model.fit(_pairs(feats[:300], w, 120, rng))
    test = _pairs(feats[300:], w, 200, rng)
    acc = np.mean(
        [
            model.expected_reward(p.preferred[None])[0] > model.expected_reward(p.other[None])[0]
            for p in test
        ]
    )
    assert acc > 0.8
    sigma = model.uncertainty(feats)
    assert sigma.shape == (400,) and np.all(sigma >= 0) and sigma.max() > 0
    assert np.isfinite(model.last_loss)


def test_seeded_training_is_reproducible_and_handles_choices_and_rankings(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    feats = rng.standard_normal((30, 4))
    ev: list[ChoiceEvidence | RankingEvidence] = [
        ChoiceEvidence(feats[[0, 1, 2]], None),
        ChoiceEvidence(feats[[3, 4, 5]], 1),
        RankingEvidence(feats[6:11]),
    ]
    a = NeuralReward(4, seed=5, n_members=2, epochs=5, hidden=16).fit(ev)
    b = NeuralReward(4, seed=5, n_members=2, epochs=5, hidden=16).fit(ev)
    np.testing.assert_allclose(a.expected_reward(feats), b.expected_reward(feats))
    path = tmp_path / "reward.pt"
    a.save(path)
    c = NeuralReward.load(path)
    np.testing.assert_allclose(c.expected_reward(feats), a.expected_reward(feats))
    a.update(PreferenceEvidence(feats[12], feats[13]))
    assert a.n_answers == 4
    (tmp_path / "bad.pt").write_bytes(b"nope")
    with pytest.raises(ValidationError):
        NeuralReward.load(tmp_path / "bad.pt")


def test_extreme_features_stay_finite() -> None:
    rng = np.random.default_rng(3)
    feats = rng.standard_normal((20, 4)) * 1e6
    feats[:5] = 0.0
    model = NeuralReward(4, seed=0, n_members=2, epochs=3, hidden=16)
    model.fit([PreferenceEvidence(feats[i], feats[i + 1]) for i in range(0, 18, 2)])
    assert np.all(np.isfinite(model.expected_reward(feats)))
    assert np.all(np.isfinite(model.uncertainty(feats)))
