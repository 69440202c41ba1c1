"""Triplet sampling from presented sets, and triplet accuracy.

From one presented set D (explored D^ex, ignored D^ig), CLEA draws a triplet with probability ½
as (anchor, positive) ∈ D^ex, negative ∈ D^ig, and otherwise as (anchor, positive) ∈ D^ig,
negative ∈ D^ex. A side with a single item cannot give an anchor and a distinct positive; then
the other orientation is used. A set with one explored and one ignored item gives no triplet.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IndexedSet:
    """A presented set as indices into an item table."""

    explored: np.ndarray
    """Item indices tried, shape (E,), int64."""
    ignored: np.ndarray
    """Item indices not tried, shape (I,), int64."""
    user: str = ""
    """Who saw it."""

    @property
    def can_sample(self) -> bool:
        """True when at least one orientation is possible."""
        ne, ni = len(self.explored), len(self.ignored)
        return ne >= 1 and ni >= 1 and (ne >= 2 or ni >= 2)


def sample_triplet(s: IndexedSet, rng: np.random.Generator) -> tuple[int, int, int]:
    """One (anchor, positive, negative) of item indices from ``s``.

    Raises:
        ValueError: the set cannot give a triplet (see :attr:`IndexedSet.can_sample`).
    """
    if not s.can_sample:
        raise ValueError(
            "presented set needs ≥ 1 explored, ≥ 1 ignored and one side with ≥ 2 items"
        )
    explored_side = bool(rng.random() < 0.5)
    if explored_side and len(s.explored) < 2:
        explored_side = False
    elif not explored_side and len(s.ignored) < 2:
        explored_side = True
    same, other = (s.explored, s.ignored) if explored_side else (s.ignored, s.explored)
    i, j = rng.choice(len(same), size=2, replace=False)
    k = rng.integers(len(other))
    return int(same[i]), int(same[j]), int(other[k])


def sample_triplets(
    sets: Sequence[IndexedSet], order: Sequence[int], rng: np.random.Generator
) -> np.ndarray:
    """One triplet from each set ``sets[order[t]]``, shape (len(order), 3), int64."""
    out = np.empty((len(order), 3), dtype=np.int64)
    for t, idx in enumerate(order):
        out[t] = sample_triplet(sets[int(idx)], rng)
    return out


def validation_triplets(
    sets: Sequence[IndexedSet], *, per_set: int = 20, seed: int = 0
) -> np.ndarray:
    """A fixed sample of triplets for validation: ``per_set`` from each set, shape (M, 3).

    Drawn once with ``seed`` so every epoch is scored on the same triplets.
    """
    rng = np.random.default_rng(seed)
    rows = [sample_triplet(s, rng) for s in sets if s.can_sample for _ in range(per_set)]
    return np.asarray(rows, dtype=np.int64).reshape(-1, 3)


def triplet_accuracy(features: np.ndarray, triplets: np.ndarray) -> float:
    """Fraction of triplets with d(A, P) < d(A, N); ties count ½.

    Args:
        features: shape (N, d).
        triplets: item indices, shape (M, 3).

    Returns:
        Accuracy in [0, 1]; NaN when there are no triplets.
    """
    if len(triplets) == 0:
        return float("nan")
    f = np.asarray(features, dtype=np.float64)
    a, p, n = f[triplets[:, 0]], f[triplets[:, 1]], f[triplets[:, 2]]
    dp = ((a - p) ** 2).sum(-1)
    dn = ((a - n) ** 2).sum(-1)
    return float(np.mean((dp < dn) + 0.5 * (dp == dn)))
