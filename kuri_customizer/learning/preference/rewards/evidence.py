"""What a user tells us, as choice factors a softmax (Boltzmann) user model can score.

The vocabulary follows APReL (Bıyık et al. 2022): a pairwise :class:`PreferenceEvidence`, a
k-option :class:`ChoiceEvidence` with an optional "none of these" option, a
:class:`RankingEvidence` and, as weak evidence, an :class:`ExplorationEvidence` (the user tried
one item of a presented list). They are named ``...Evidence`` (feature-space evidence) apart
from the store's event records (:mod:`kuri_customizer.store.records`, e.g. its ``Ranking``).

Every piece of evidence reduces to one or more :class:`ChoiceFactor`: "among these options
(rows of features), the user picked row ``chosen``", with a weight. Under the softmax user

    P(chosen | options, w) = exp(β R(chosen)) / Σ_i exp(β R(option_i)),

so the log-likelihood of the evidence is the weighted sum of its factors' log-probabilities.
A "none of these" option is scored as in the CLEA study: its reward is minus the mean of the
shown options' rewards, i.e. for a linear reward it is an extra row ``-mean(options)``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from kuri_customizer.errors import ValidationError

RankingMode = Literal["plackett_luce", "pairs"]
RANKING_MODES: tuple[str, ...] = ("plackett_luce", "pairs")
DEFAULT_RANKING_MODE: RankingMode = "plackett_luce"
"""Rankings are scored with the Plackett–Luce likelihood unless asked otherwise: it is the
exact probability of the whole order under the softmax user, where the study's 10 pairs count
the same ranking as 10 independent answers (overconfident)."""


@dataclass(frozen=True)
class ChoiceFactor:
    """One softmax choice: the row ``chosen`` of ``options`` was preferred to the others."""

    options: np.ndarray
    """Shape (k, d): the options' features (a none-option already appended as a row)."""
    chosen: int
    """Index of the chosen row."""
    weight: float = 1.0
    """Multiplies this factor's log-likelihood (1 = a full answer; < 1 = weak evidence)."""


def _as_matrix(x: np.ndarray | Sequence[Sequence[float]], *, field_name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValidationError(
            f"{field_name}: expected a (k, d) feature matrix, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{field_name}: features must be finite")
    return arr


def _as_vector(x: np.ndarray | Sequence[float], *, field_name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1 or arr.shape[0] < 1:
        raise ValidationError(
            f"{field_name}: expected a (d,) feature vector, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{field_name}: features must be finite")
    return arr


@dataclass(frozen=True)
class PreferenceEvidence:
    """A pairwise comparison: ``preferred`` over ``other``."""

    preferred: np.ndarray
    """Shape (d,): features of the preferred item."""
    other: np.ndarray
    """Shape (d,): features of the other item."""
    weight: float = 1.0
    """Evidence weight."""

    def factors(self) -> list[ChoiceFactor]:
        """One two-option factor."""
        a = _as_vector(self.preferred, field_name="preference.preferred")
        b = _as_vector(self.other, field_name="preference.other")
        if a.shape != b.shape:
            raise ValidationError("preference: preferred and other must have the same dimension")
        return [ChoiceFactor(np.stack([a, b]), 0, float(self.weight))]


@dataclass(frozen=True)
class ChoiceEvidence:
    """A k-option query answered with one option, or with "none of these" (``chosen=None``)."""

    options: np.ndarray
    """Shape (k, d): the shown options."""
    chosen: int | None
    """Index of the chosen option, or None for "none of these"."""
    none_option: bool = True
    """Whether "none of these" was offered (it then competes as an extra option)."""
    weight: float = 1.0
    """Evidence weight."""

    def factors(self) -> list[ChoiceFactor]:
        """One factor with k (+1 for the none-option) rows."""
        opts = _as_matrix(self.options, field_name="choice.options")
        k = opts.shape[0]
        if self.chosen is None:
            if not self.none_option:
                raise ValidationError("choice.chosen: None needs none_option=True")
            chosen = k
        else:
            chosen = int(self.chosen)
            if not 0 <= chosen < k:
                raise ValidationError(f"choice.chosen: expected 0..{k - 1} or None, got {chosen}")
        if self.none_option:
            opts = np.vstack([opts, -opts.mean(axis=0, keepdims=True)])
        elif k < 2:
            raise ValidationError("choice.options: need at least 2 options without a none-option")
        return [ChoiceFactor(opts, chosen, float(self.weight))]


@dataclass(frozen=True)
class RankingEvidence:
    """Items ordered from worst to best (the study's 5-item rankings)."""

    worst_to_best: np.ndarray
    """Shape (m, d): row 0 the least preferred, the last row the most preferred."""
    mode: RankingMode = DEFAULT_RANKING_MODE
    """``plackett_luce`` (default): best of all, then best of the rest, ...; ``pairs``: the
    m(m-1)/2 pairwise comparisons (the study's reading: 10 pairs for 5 items)."""
    weight: float = 1.0
    """Evidence weight (per factor)."""

    def factors(self) -> list[ChoiceFactor]:
        """m − 1 Plackett–Luce factors or m(m−1)/2 pair factors."""
        items = _as_matrix(self.worst_to_best, field_name="ranking.worst_to_best")
        m = items.shape[0]
        if m < 2:
            raise ValidationError("ranking.worst_to_best: need at least 2 items")
        if self.mode not in RANKING_MODES:
            raise ValidationError(
                f"ranking.mode: expected one of {RANKING_MODES}, got {self.mode!r}"
            )
        out: list[ChoiceFactor] = []
        if self.mode == "plackett_luce":
            best_first = items[::-1]
            for j in range(m - 1):
                out.append(ChoiceFactor(best_first[j:], 0, float(self.weight)))
        else:
            for hi in range(m):
                for lo in range(hi):
                    out.append(
                        ChoiceFactor(np.stack([items[hi], items[lo]]), 0, float(self.weight))
                    )
        return out


@dataclass(frozen=True)
class ExplorationEvidence:
    """Weak evidence: the user tried ``tried`` out of a presented list, ignoring the rest."""

    tried: np.ndarray
    """Shape (d,): features of the tried item."""
    ignored: np.ndarray
    """Shape (m, d): features of the items shown with it and not tried."""
    weight: float = 0.1
    """Evidence weight; small because a try means "looked interesting", not "preferred"."""

    def factors(self) -> list[ChoiceFactor]:
        """One factor: the tried item chosen among itself and the ignored ones."""
        t = _as_vector(self.tried, field_name="exploration.tried")
        ign = np.asarray(self.ignored, dtype=np.float64)
        if ign.size == 0:
            return []
        ign = _as_matrix(ign, field_name="exploration.ignored")
        if ign.shape[1] != t.shape[0]:
            raise ValidationError("exploration: tried and ignored must have the same dimension")
        if self.weight <= 0:
            return []
        return [ChoiceFactor(np.vstack([t, ign]), 0, float(self.weight))]


Evidence = PreferenceEvidence | ChoiceEvidence | RankingEvidence | ExplorationEvidence
"""Any piece of evidence a reward model accepts."""


def factors_of(evidence: Evidence | Iterable[Evidence]) -> list[ChoiceFactor]:
    """The choice factors of one piece of evidence or of several."""
    items = (
        [evidence]
        if isinstance(
            evidence, (PreferenceEvidence, ChoiceEvidence, RankingEvidence, ExplorationEvidence)
        )
        else evidence
    )
    out: list[ChoiceFactor] = []
    for ev in items:
        if not isinstance(
            ev, (PreferenceEvidence, ChoiceEvidence, RankingEvidence, ExplorationEvidence)
        ):
            raise ValidationError(
                "evidence: expected PreferenceEvidence/ChoiceEvidence/RankingEvidence/"
                f"ExplorationEvidence, got {type(ev).__name__}"
            )
        out.extend(ev.factors())
    return out


def logsumexp_rows(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """log Σ exp(x) along ``axis``, stable for any finite input (max subtracted)."""
    m = np.max(x, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    out = np.log(np.sum(np.exp(x - m), axis=axis, keepdims=True)) + m
    return np.squeeze(out, axis=axis)


def choice_log_probs(rewards: np.ndarray, *, beta: float = 1.0) -> np.ndarray:
    """Softmax log-probabilities of choosing each option.

    Args:
        rewards: shape (..., k), the options' rewards.
        beta: rationality (inverse temperature).

    Returns:
        Shape (..., k): log P(option i), each row summing (after exp) to 1.
    """
    z = beta * np.asarray(rewards, dtype=np.float64)
    z = z - np.max(z, axis=-1, keepdims=True)  # shift first: exact for huge equal rewards
    return z - np.log(np.sum(np.exp(z), axis=-1, keepdims=True))


def choice_probs(rewards: np.ndarray, *, beta: float = 1.0) -> np.ndarray:
    """Softmax choice probabilities, shape like ``rewards`` (..., k)."""
    return np.exp(choice_log_probs(rewards, beta=beta))


class FactorTable:
    """Factors stacked for vectorized scoring, grouped by their number of options.

    Within a group of k-option factors each factor is stored as its k − 1 difference rows
    φ_i − φ_chosen (option-major), so scoring is one matrix product, a reshape to
    (S, k − 1, F_k) and a log(1 + Σ exp) along the middle axis (no gathers).

    Args:
        dim: feature dimension d.
    """

    def __init__(self, dim: int) -> None:
        self.dim = int(dim)
        self.factors: list[ChoiceFactor] = []
        """Every factor, in the order added."""
        self.weights = np.zeros(0)
        """Shape (F,): factor weights, in the order added."""
        self._diff: dict[int, np.ndarray] = {}
        self._diff32: dict[int, np.ndarray] = {}
        self.max_diff_norm = 0.0
        """Largest ‖φ_i − φ_chosen‖ of any factor (bounds every utility difference)."""
        self._ids: dict[int, np.ndarray] = {}

    @property
    def n_factors(self) -> int:
        """Number of factors F."""
        return len(self.factors)

    def extend(self, factors: Sequence[ChoiceFactor]) -> FactorTable:
        """Append ``factors``; returns a table holding only the new ones."""
        new = FactorTable(self.dim)
        for f in factors:
            if f.options.ndim != 2 or f.options.shape[1] != self.dim:
                raise ValidationError(
                    f"evidence: expected options of dimension {self.dim}, got shape {f.options.shape}"
                )
            if f.options.shape[0] < 2:
                raise ValidationError("evidence: a choice needs at least 2 options")
            if not 0 <= f.chosen < f.options.shape[0]:
                raise ValidationError(f"evidence: chosen index {f.chosen} out of range")
        new._add(factors, 0)
        self._add(factors, self.n_factors)
        return new

    def _add(self, factors: Sequence[ChoiceFactor], offset: int) -> None:
        by_k: dict[int, list[tuple[int, np.ndarray]]] = {}
        for j, f in enumerate(factors):
            opts = np.asarray(f.options, dtype=np.float64)
            order = np.r_[f.chosen, np.delete(np.arange(opts.shape[0]), f.chosen)]
            by_k.setdefault(opts.shape[0], []).append((offset + j, opts[order]))
        for k, items in by_k.items():
            block = np.stack([o for _, o in items], axis=1)  # (k, F_k, d), option-major
            ids = np.array([i for i, _ in items], dtype=np.int64)
            diff = block[1:] - block[:1]  # (k − 1, F_k, d): φ_i − φ_chosen
            self.max_diff_norm = max(
                self.max_diff_norm, float(np.max(np.linalg.norm(diff, axis=2)))
            )
            if k in self._diff:
                ids = np.concatenate([self._ids[k], ids])
                diff = np.concatenate([self._diff[k].reshape(k - 1, -1, self.dim), diff], axis=1)
            self._ids[k] = ids
            self._diff[k] = diff.reshape(-1, self.dim)
            self._diff32[k] = self._diff[k].astype(np.float32)
        self.factors.extend(factors)
        self.weights = np.concatenate([self.weights, [float(f.weight) for f in factors]])

    def log_probs_and_gradient(
        self,
        samples: np.ndarray,
        effective_weights: np.ndarray | None = None,
        *,
        beta: float,
        gradient: bool = True,
        fast: bool = False,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Per-factor log P(chosen) and the gradient of the weighted log-likelihood.

        With utility differences a_i = β w·(φ_i − φ_c) over the non-chosen options i,
        log P(c) = −log(1 + Σ_i exp a_i) and its gradient is −β Σ_i p_i (φ_i − φ_c), p_i the
        softmax probability of option i. Scoring differences needs one row fewer per factor
        than scoring options, and when every |a_i| is small enough for exp (always, for
        unit-scale features and w in the unit ball) no max has to be subtracted.

        Args:
            samples: shape (S, d), reward weights w.
            effective_weights: shape (F,), weights to differentiate with (default: the
                factors' own weights).
            beta: rationality β.
            gradient: also return the gradient.
            fast: compute in float32 (about twice as fast) when every utility difference is
                small enough (β·‖φ_i − φ_c‖·√d < 1e4) for float32 to be accurate.

        Returns:
            (log_probs (S, F), each ≤ 0; gradient (S, d) with respect to w, or None).
        """
        use32 = fast and beta * self.max_diff_norm * np.sqrt(self.dim) < 1e4
        dt = np.float32 if use32 else np.float64
        # β folded into w (S·d products) rather than into the utilities (S·(k − 1)·F)
        w = np.multiply(samples, beta, dtype=dt)
        s = w.shape[0]
        eff = self.weights if effective_weights is None else effective_weights
        single = len(self._diff) == 1
        lp = np.zeros((s, self.n_factors)) if not single else None
        grad = (np.zeros((s, self.dim)) if not single else None) if gradient else None
        for k, rows in (self._diff32 if use32 else self._diff).items():
            ids = self._ids[k]
            a = w @ rows.T  # (S, (k − 1)·F_k), option-major: β w·(φ_i − φ_c)
            a3 = a.reshape(s, k - 1, ids.shape[0])
            if float(np.max(a)) < 60.0:  # exp cannot overflow: no shift needed
                e = np.exp(a3)
                tot = e[:, 0].copy()
                for j in range(1, k - 1):
                    tot += e[:, j]
                denom = tot + 1.0
                # log(1 + Σ) rather than log1p(Σ): numpy's log is vectorized and log1p is not
                # (5× slower here); the absolute error is below float32's resolution of a
                lp_k = -np.log(denom)
            else:  # stable: shift by m = max(0, max_i a_i)
                m = np.maximum(np.max(a3, axis=1), 0.0)
                e = np.exp(a3 - m[:, None, :])
                base = np.exp(-m)
                tot = e.sum(axis=1)
                denom = base + tot
                lp_k = -(m + np.log(denom))
            lp_k = np.minimum(lp_k, 0.0).astype(np.float64, copy=False)
            if lp is None:
                lp = lp_k
            else:
                lp[:, ids] = lp_k
            if gradient:
                e *= ((-beta) * eff[ids].astype(dt) / denom)[:, None, :]
                if single:
                    grad = (e.reshape(s, -1) @ rows).astype(np.float64, copy=False)
                elif grad is not None:
                    grad += e.reshape(s, -1) @ rows
        if lp is None:
            lp = np.zeros((s, 0))
        return lp, grad

    def factor_log_probs(self, samples: np.ndarray, *, beta: float) -> np.ndarray:
        """Shape (S, F): log P(chosen) of every factor under each sample w (S, d)."""
        return self.log_probs_and_gradient(samples, beta=beta, gradient=False)[0]

    def log_likelihood(self, samples: np.ndarray, *, beta: float) -> np.ndarray:
        """Shape (S,): Σ_f weight_f · log P(chosen_f) under each sample w (S, d)."""
        return self.factor_log_probs(samples, beta=beta) @ self.weights
