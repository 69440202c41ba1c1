"""Quality measures of the auditory library: MFCC-statistics near-duplicates.

Near-duplicate, precisely: sound A is a near-duplicate when some other sound B has MFCC
statistics (``auditory_dsp.mfcc_stats``: means of MFCC 1–12 over each third of the sound and
their standard deviations, 48 numbers in dB-scaled cepstral units) within Euclidean distance
``NEAR_DUP_DIST`` of A's. The threshold is calibrated: detuning a built-in sound by 3 % (half
a semitone) moves its statistics by more than 4.0 for about 90 % of the library, so sounds
closer than that are no more different than a slightly detuned copy.
"""

from __future__ import annotations

import numpy as np

NEAR_DUP_DIST = 4.0
"""Euclidean distance between MFCC statistics below which two sounds count as the same."""


def nearest_distances(stats: np.ndarray, *, block: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Each row's nearest other row.

    Args:
        stats: shape (N, D).

    Returns:
        (distances (N,), indices (N,)) of the nearest other row.
    """
    x = np.asarray(stats, np.float64)
    sq = (x**2).sum(axis=1)
    dist = np.empty(len(x))
    idx = np.empty(len(x), int)
    for lo in range(0, len(x), block):
        part = x[lo : lo + block]
        d2 = sq[lo : lo + block, None] + sq[None, :] - 2.0 * part @ x.T
        d2[np.arange(len(part)), np.arange(lo, lo + len(part))] = np.inf
        j = d2.argmin(axis=1)
        idx[lo : lo + len(part)] = j
        dist[lo : lo + len(part)] = np.sqrt(np.maximum(d2[np.arange(len(part)), j], 0.0))
    return dist, idx


def near_duplicates(stats: np.ndarray, *, max_dist: float = NEAR_DUP_DIST) -> np.ndarray:
    """Shape (N,) bool: True where another sound's statistics lie within ``max_dist``."""
    dist, _ = nearest_distances(stats)
    return dist < max_dist
