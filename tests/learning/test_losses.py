"""Loss values on hand-made cases and their invariants (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kuri_customizer.learning.features.losses import (
    kl_loss,
    recon_loss,
    sq_dist,
    symmetric_triplet_loss,
    triplet_loss,
)

feats = arrays(np.float32, (4, 3), elements=st.floats(-10, 10, width=32))


def t(x: list) -> torch.Tensor:
    return torch.tensor(x, dtype=torch.float32)


def test_triplet_hand_made() -> None:
    a, p, n = t([[0.0, 0.0]]), t([[1.0, 0.0]]), t([[3.0, 0.0]])
    # d(a,p)=1, d(a,n)=9: margin 2 met -> 0; margin 10 -> 1 - 9 + 10 = 2
    assert triplet_loss(a, p, n, margin=2.0).item() == 0.0
    assert triplet_loss(a, p, n, margin=10.0).item() == pytest.approx(2.0)
    # swapped roles: d(a,n)=1 < d(a,p)=9 -> 9 - 1 + .1
    assert triplet_loss(a, n, p, margin=0.1).item() == pytest.approx(8.1)
    # symmetric: L(a,p,n) + L(p,a,n); d(p,n)=4 -> 1 - 4 + 10 = 7 -> 2 + 7
    assert symmetric_triplet_loss(a, p, n, margin=10.0).item() == pytest.approx(9.0)


@given(feats, feats, feats, st.floats(0, 5))
@settings(max_examples=60, deadline=None)
def test_symmetric_in_anchor_positive(
    a: np.ndarray, p: np.ndarray, n: np.ndarray, m: float
) -> None:
    ta, tp, tn = map(torch.from_numpy, (a, p, n))
    assert torch.allclose(
        symmetric_triplet_loss(ta, tp, tn, margin=m),
        symmetric_triplet_loss(tp, ta, tn, margin=m),
        atol=1e-3,
    )


@given(feats, feats, st.floats(0, 5))
@settings(max_examples=60, deadline=None)
def test_zero_when_margin_met_and_nonnegative(a: np.ndarray, p: np.ndarray, m: float) -> None:
    ta, tp = torch.from_numpy(a), torch.from_numpy(p)
    # a negative far beyond the margin on every row
    far = ta + torch.sqrt(sq_dist(ta, tp) + m + 1.0)[:, None] * 2.0
    assert torch.all(triplet_loss(ta, tp, far, margin=m) == 0)
    rnd = torch.from_numpy(np.roll(a, 1, axis=0))
    assert torch.all(triplet_loss(ta, tp, rnd, margin=m) >= 0)


def test_recon_and_kl() -> None:
    x = torch.zeros(2, 3, 4)
    assert torch.equal(recon_loss(x, x), torch.zeros(2))
    assert recon_loss(x + 2.0, x).tolist() == [4.0, 4.0]
    with pytest.raises(ValueError):
        recon_loss(torch.zeros(2, 3), torch.zeros(2, 4))
    mu, lv = torch.zeros(3, 5), torch.zeros(3, 5)
    assert torch.allclose(kl_loss(mu, lv), torch.zeros(3))
    # KL of N(1, 1) to N(0, 1) per dim = 0.5
    assert torch.allclose(kl_loss(mu + 1.0, lv), torch.full((3,), 0.5))


@given(
    arrays(np.float32, (3, 4), elements=st.floats(-5, 5, width=32)),
    arrays(np.float32, (3, 4), elements=st.floats(-5, 5, width=32)),
)
@settings(max_examples=40, deadline=None)
def test_kl_nonnegative(mu: np.ndarray, lv: np.ndarray) -> None:
    assert torch.all(kl_loss(torch.from_numpy(mu), torch.from_numpy(lv)) >= -1e-5)
