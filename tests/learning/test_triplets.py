"""Triplet sampling: both orientations, the single-item-side rule, accuracy."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kuri_customizer.learning.features.triplets import (
    IndexedSet,
    sample_triplet,
    sample_triplets,
    triplet_accuracy,
    validation_triplets,
)


def mk(ex: list[int], ig: list[int]) -> IndexedSet:
    return IndexedSet(np.array(ex, dtype=np.int64), np.array(ig, dtype=np.int64))


def test_both_orientations_about_half() -> None:
    s = mk([0, 1, 2], [10, 11, 12, 13])
    rng = np.random.default_rng(0)
    trips = [sample_triplet(s, rng) for _ in range(2000)]
    explored_anchor = sum(a < 10 for a, _, _ in trips)
    assert 850 < explored_anchor < 1150
    for a, p, n in trips:
        assert a != p
        assert (a < 10) == (p < 10) != (n < 10)  # a, p on one side, n on the other


def test_single_item_side_uses_other_orientation() -> None:
    rng = np.random.default_rng(1)
    one_explored = mk([5], [10, 11, 12])
    for _ in range(200):
        a, p, n = sample_triplet(one_explored, rng)
        assert n == 5 and {a, p} <= {10, 11, 12}
    one_ignored = mk([1, 2, 3], [10])
    for _ in range(200):
        a, p, n = sample_triplet(one_ignored, rng)
        assert n == 10 and {a, p} <= {1, 2, 3}


def test_unsampleable_sets() -> None:
    assert not mk([1], [2]).can_sample
    assert not mk([], [1, 2, 3]).can_sample
    assert not mk([1, 2], []).can_sample
    with pytest.raises(ValueError):
        sample_triplet(mk([1], [2]), np.random.default_rng(0))
    assert len(validation_triplets([mk([1], [2])], per_set=5)) == 0


@given(st.integers(1, 6), st.integers(1, 6), st.integers(0, 2**31))
@settings(max_examples=80, deadline=None)
def test_triplets_always_valid(ne: int, ni: int, seed: int) -> None:
    s = mk(list(range(ne)), list(range(100, 100 + ni)))
    rng = np.random.default_rng(seed)
    if not s.can_sample:
        return
    trips = sample_triplets([s], [0] * 10, rng)
    for a, p, n in trips:
        assert a != p and (a < 100) == (p < 100) and (a < 100) != (n < 100)


def test_seeded_and_accuracy() -> None:
    sets = [mk([0, 1], [2, 3, 4]), mk([2], [0, 1, 4])]
    assert np.array_equal(validation_triplets(sets, seed=3), validation_triplets(sets, seed=3))
    feats = np.array([[0.0], [0.1], [5.0], [6.0], [7.0]])
    trips = np.array([[0, 1, 2], [2, 3, 0], [0, 2, 1], [0, 0, 0]])
    # correct, correct, wrong, tie
    assert triplet_accuracy(feats, trips) == pytest.approx((1 + 1 + 0 + 0.5) / 4)
    assert np.isnan(triplet_accuracy(feats, np.zeros((0, 3), dtype=np.int64)))
