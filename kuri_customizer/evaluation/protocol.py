"""Scoring one feature matrix on a set of ranking participants (the paper's study-2 protocol).

    parts = [EvalParticipant(...)]                      # pairs/favorite/exemplars as rows of F
    res = score_features(F, parts, seeds=3, dims_label=8, do_completeness=False)

Every participant's 100 pairs are split 70/30 per seed (:func:`ranking.split_pairs`). Pairs that
contain the favorite are then removed from the *training evidence* (:func:`split_evidence`):
w_true is built from the favorite, so a learner told "the favorite beats x" is told about w_true
itself. Test pairs keep them. The linear
reward (``learning.preference.rewards.linear.LinearBayesReward``) answers 100 queries cycled from
the 70 training pairs (:func:`metrics.query_order`); the neural reward
(``learning.preference.rewards.neural.NeuralReward``) is fitted on the 70 and scored on the 30 held-out
pairs and, labelled ``train``, on the 70 (what the paper published).

Features are rescaled by one global factor so their mean row norm is 1 (directions, and so every
cosine, are unchanged): the linear learner's rationality β then means the same for every
method, whatever scale an encoder happened to learn.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.evaluation import metrics
from kuri_customizer.evaluation.ranking import split_pairs
from kuri_customizer.names import Modality, Signal

RewardFitter = Callable[[np.ndarray, np.ndarray, int], np.ndarray]
"""fit(F (N, d), train_pairs (P, 2) [loser, winner], seed) -> rewards of all rows (N,)."""


@dataclass(frozen=True)
class EvalParticipant:
    """One evaluation participant, with items as rows of the feature matrix."""

    pid: str
    """``study:12`` or ``sim:3``."""
    signal: Signal
    modality: Modality
    pairs: np.ndarray
    """Shape (P, 2), rows [loser, winner] (study: P = 100)."""
    favorite: int
    """Row of the overall favorite (w_true = Φ(favorite))."""
    exemplars: tuple[int, ...]
    """Rows of the designers' final signals for the same signal and modality."""


@dataclass(frozen=True)
class ParticipantScore:
    """Every number of one participant under one feature matrix, averaged over seeds."""

    pid: str
    tpa_test: float
    """Neural-reward accuracy on the held-out pairs (nan when not computed)."""
    tpa_train: float
    """Neural-reward accuracy on its own training pairs (the paper's published "TPA")."""
    auc: float
    """AUC of the paper's alignment curve (mean over posterior of cos)."""
    auc_mean: float
    """AUC of the authors' variant (cos of the posterior mean)."""
    final_alignment: float
    """Paper's alignment after the last query."""
    explainability: float
    """max cosine of Φ(favorite) with the exemplars (nan when there are none)."""
    explainability_centered: float
    """The same after subtracting the library's mean feature (labelled extra)."""
    curve: np.ndarray
    """Mean paper-alignment curve over seeds, shape (Q + 1,)."""
    curve_mean: np.ndarray
    """Mean authors'-variant curve over seeds, shape (Q + 1,)."""
    favorite_pairs_removed: float = 0.0
    """Training pairs containing the favorite, removed from the evidence (mean over seeds)."""


@dataclass(frozen=True)
class Evidence:
    """One seed's split of a participant's pairs into training evidence and test pairs."""

    train: np.ndarray
    """[loser, winner] rows the learners see, shape (P, 2)."""
    test: np.ndarray
    """Held-out rows, shape (30, 2) for 100 pairs (favorite pairs kept)."""
    removed: int
    """Training rows that contained the favorite (left out of ``train``)."""


def split_evidence(part: EvalParticipant, seed: int, *, drop_favorite: bool = True) -> Evidence:
    """The 70/30 split of seed ``seed`` (the same rows in every protocol), and the training
    evidence without the pairs that contain the favorite (when ``drop_favorite``)."""
    split = split_pairs(part.pairs, rng=np.random.default_rng([seed, _pid_key(part.pid)]))
    tr, te = part.pairs[split.train], part.pairs[split.test]
    if not drop_favorite:
        return Evidence(tr, te, 0)
    keep = ~(tr == part.favorite).any(axis=1)
    return Evidence(tr[keep], te, int((~keep).sum()))


def scale_features(features: np.ndarray) -> np.ndarray:
    """F / mean row norm (float64); shape (N, d) kept."""
    f = np.asarray(features, dtype=np.float64)
    if f.ndim != 2 or not np.isfinite(f).all():
        raise ValidationError(f"features: expected a finite (N, d) matrix, got shape {f.shape}")
    norm = float(np.linalg.norm(f, axis=1).mean())
    return f / norm if norm > 0 else f


def alignment_curves(
    features: np.ndarray,
    pairs: np.ndarray,
    w_true: np.ndarray,
    *,
    rng: np.random.Generator,
    n_queries: int = 100,
    n_particles: int = 768,
    beta: float = 20.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Alignment after 0..n_queries queries cycled from ``pairs``.

    Args:
        features: Φ of every row, shape (N, d) (noisy ones for the robustness test).
        pairs: training pairs [loser, winner], shape (P, 2).
        w_true: Φ(favorite), shape (d,) (kept clean under feature noise).
        rng: orders the queries and drives the posterior sampler.

    Returns:
        ``(paper, authors)``: shape (n_queries + 1,) each; index 0 is the prior.
    """
    from kuri_customizer.learning.preference.rewards.evidence import PreferenceEvidence
    from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward

    d = features.shape[1]
    order = metrics.query_order(len(pairs), n_queries=n_queries, rng=rng)
    reward = LinearBayesReward(d, n_particles=n_particles, rng=rng, beta=beta)
    paper = np.empty(n_queries + 1)
    authors = np.empty(n_queries + 1)
    paper[0] = metrics.alignment(reward.samples, w_true, reward.weights)
    authors[0] = metrics.alignment_of_mean(reward.samples, w_true, reward.weights)
    for q, k in enumerate(order, start=1):
        loser, winner = pairs[k]
        reward.update(PreferenceEvidence(features[winner], features[loser]))
        paper[q] = metrics.alignment(reward.samples, w_true, reward.weights)
        authors[q] = metrics.alignment_of_mean(reward.samples, w_true, reward.weights)
    return paper, authors


def score_participant(
    features: np.ndarray,
    part: EvalParticipant,
    *,
    seeds: Sequence[int],
    fit: RewardFitter | None,
    n_queries: int = 100,
    n_particles: int = 768,
    drop_favorite: bool = True,
) -> ParticipantScore:
    """Score one participant: completeness (if ``fit``), alignment AUCs, explainability.

    The learners see :func:`split_evidence`'s training evidence (no favorite pair when
    ``drop_favorite``); held-out accuracy is on the seed's test pairs.
    """
    F = scale_features(features)
    w_true = F[part.favorite]
    test, train, curves, curves_m, removed = [], [], [], [], []
    for seed in seeds:
        rng = np.random.default_rng([seed, _pid_key(part.pid)])
        ev = split_evidence(part, seed, drop_favorite=drop_favorite)
        rng.permutation(len(part.pairs))  # the split's draw: query orders as before
        tr, te = ev.train, ev.test
        removed.append(ev.removed)
        if fit is not None:
            r = fit(F, tr, seed)
            test.append(metrics.preference_accuracy(r, te))
            train.append(metrics.preference_accuracy(r, tr))
        if n_queries > 0:
            c, cm = alignment_curves(
                F, tr, w_true, rng=rng, n_queries=n_queries, n_particles=n_particles
            )
            curves.append(c)
            curves_m.append(cm)
    curve = np.mean(curves, axis=0) if curves else np.full(1, np.nan)
    curve_m = np.mean(curves_m, axis=0) if curves_m else np.full(1, np.nan)
    expl = (
        metrics.nearest_exemplar_cosine(F[part.favorite], F[list(part.exemplars)])
        if part.exemplars
        else float("nan")
    )
    centered = F - F.mean(axis=0, keepdims=True)
    expl_c = (
        metrics.nearest_exemplar_cosine(centered[part.favorite], centered[list(part.exemplars)])
        if part.exemplars
        else float("nan")
    )
    return ParticipantScore(
        pid=part.pid,
        tpa_test=float(np.mean(test)) if test else float("nan"),
        tpa_train=float(np.mean(train)) if train else float("nan"),
        auc=float(np.mean([metrics.curve_auc(c) for c in curves])) if curves else float("nan"),
        auc_mean=float(np.mean([metrics.curve_auc(c) for c in curves_m]))
        if curves_m
        else float("nan"),
        final_alignment=float(curve[-1]),
        explainability=expl,
        explainability_centered=expl_c,
        curve=curve,
        curve_mean=curve_m,
        favorite_pairs_removed=float(np.mean(removed)) if removed else 0.0,
    )


def noise_final_alignment(
    features: np.ndarray,
    part: EvalParticipant,
    eps: float,
    *,
    seeds: Sequence[int],
    n_queries: int = 100,
    n_particles: int = 768,
    drop_favorite: bool = True,
) -> float:
    """Mean final alignment (paper's definition) when the learner sees Φ + ε·N(0, 1).

    The noise is drawn once per seed over the whole (rescaled) feature matrix; w_true stays the
    clean Φ(favorite).
    """
    F = scale_features(features)
    out = []
    for seed in seeds:
        rng = np.random.default_rng([seed, _pid_key(part.pid), int(round(eps * 1000))])
        noisy = metrics.add_feature_noise(F, eps, rng=rng)
        c, _ = alignment_curves(
            noisy,
            split_evidence(part, seed, drop_favorite=drop_favorite).train,
            F[part.favorite],
            rng=rng,
            n_queries=n_queries,
            n_particles=n_particles,
        )
        out.append(c[-1])
    return float(np.mean(out))


def _pid_key(pid: str) -> int:
    """A stable integer for a participant id (seeds per participant)."""
    return zlib.crc32(pid.encode("utf-8"))
