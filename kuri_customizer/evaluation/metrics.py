"""The paper's evaluation metrics as pure functions (numpy in, numbers out).

- Completeness: :func:`preference_accuracy` of a reward on held-out pairs (and, labelled, on the
  training pairs, which is what the paper published).
- Simplicity / minimality: :func:`alignment` (the paper's definition: mean over posterior
  samples of cos(w_true, w)), :func:`alignment_of_mean` (the authors' code: cos of the posterior
  mean), an alignment curve over :func:`query_order` and its :func:`curve_auc`.
- Explainability: :func:`nearest_exemplar_cosine`.
- Robustness: :func:`add_feature_noise`; time-weighted training: :func:`time_weights`.
- Statistics: :func:`paired_tests` (paired t-tests, Bonferroni-corrected).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from kuri_customizer.errors import ValidationError

_EPS = 1e-12


def preference_accuracy(rewards: np.ndarray, pairs: np.ndarray) -> float:
    """Fraction of pairs ``[loser, winner]`` whose winner gets the higher reward.

    Ties count one half (a constant reward scores .5, not 0 or 1).

    Args:
        rewards: reward of every item, shape (N,).
        pairs: rows [loser, winner] indexing ``rewards``, shape (P, 2), P ≥ 1.
    """
    r = np.asarray(rewards, dtype=np.float64)
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if len(p) == 0:
        raise ValidationError("preference_accuracy: no pairs")
    diff = r[p[:, 1]] - r[p[:, 0]]
    return float(np.mean((diff > 0) + 0.5 * (diff == 0)))


def cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cosine similarity along the last axis (0 where a vector is zero); broadcasts."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    num = np.sum(a * b, axis=-1)
    den = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
    return np.where(den > _EPS, num / np.maximum(den, _EPS), 0.0)


def _normalized_weights(weights: np.ndarray | None, n: int) -> np.ndarray:
    if weights is None:
        return np.full(n, 1.0 / n)
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n,) or np.any(w < 0) or not np.isfinite(w).all() or w.sum() <= 0:
        raise ValidationError("alignment: weights must be (S,) non-negative and sum > 0")
    return w / w.sum()


def alignment(samples: np.ndarray, w_true: np.ndarray, weights: np.ndarray | None = None) -> float:
    """The paper's alignment: E_posterior[cos(w_true, w)] = Σ_s p_s cos(w_true, w_s).

    Args:
        samples: posterior samples of w, shape (S, d).
        w_true: the reference direction (Φ(favorite)), shape (d,).
        weights: posterior weight of each sample, shape (S,) (uniform when None).
    """
    s = np.asarray(samples, dtype=np.float64)
    p = _normalized_weights(weights, len(s))
    return float(np.sum(p * cosine(s, w_true[None, :])))


def alignment_of_mean(
    samples: np.ndarray, w_true: np.ndarray, weights: np.ndarray | None = None
) -> float:
    """The authors' code's variant: cos(w_true, E_posterior[w])."""
    s = np.asarray(samples, dtype=np.float64)
    p = _normalized_weights(weights, len(s))
    return float(cosine(p @ s, np.asarray(w_true, dtype=np.float64)))


def query_order(n_train: int, *, n_queries: int = 100, rng: np.random.Generator) -> np.ndarray:
    """Which training pair each of ``n_queries`` queries asks: the training pairs in a seeded
    random order, cycled (a new permutation each pass) until ``n_queries`` are drawn.

    With 70 training pairs, 100 queries = one full pass + 30 pairs of a second pass.

    Returns:
        Indices into the training pairs, shape (n_queries,).
    """
    if n_train < 1:
        raise ValidationError("query_order: no training pairs")
    passes = -(-n_queries // n_train)
    return np.concatenate([rng.permutation(n_train) for _ in range(passes)])[:n_queries]


def curve_auc(curve: np.ndarray) -> float:
    """Normalized area under an alignment curve a(0..Q) (a(0) = before any query).

    AUC = (1/Q) ∫_0^Q a(q) dq by the trapezoid rule: the mean height of the curve, in the
    curve's units (alignment ∈ [-1, 1]; a constant curve c gives c).
    """
    y = np.asarray(curve, dtype=np.float64)
    if y.ndim != 1 or len(y) < 2:
        raise ValidationError("curve_auc: need a curve of at least 2 points")
    return float(np.sum((y[1:] + y[:-1]) / 2.0) / (len(y) - 1))


def nearest_exemplar_cosine(favorite: np.ndarray, exemplars: np.ndarray) -> float:
    """Explainability: max_j cos(Φ(favorite), Φ(exemplar_j)) over the designers' exemplars.

    Args:
        favorite: shape (d,).
        exemplars: the final signals of the same signal and modality, shape (E, d), E ≥ 1.
    """
    ex = np.asarray(exemplars, dtype=np.float64).reshape(-1, np.asarray(favorite).shape[-1])
    if len(ex) == 0:
        raise ValidationError("nearest_exemplar_cosine: no exemplars")
    return float(np.max(cosine(ex, np.asarray(favorite, dtype=np.float64)[None, :])))


def add_feature_noise(features: np.ndarray, eps: float, *, rng: np.random.Generator) -> np.ndarray:
    """Φ' = Φ + ε·N(0, 1) (same shape as ``features``)."""
    f = np.asarray(features, dtype=np.float64)
    if eps == 0:
        return f.copy()
    return f + eps * rng.standard_normal(f.shape)


def time_weights(times: Sequence[float] | np.ndarray) -> np.ndarray:
    """w(i) = i/N for the i-th (1-based) of N items in time order; shape (N,), same order as
    ``times`` (ties keep input order)."""
    t = np.asarray(times, dtype=np.float64)
    n = len(t)
    if n == 0:
        return np.zeros(0)
    ranks = np.empty(n)
    ranks[np.argsort(t, kind="stable")] = np.arange(1, n + 1)
    return ranks / n


@dataclass(frozen=True)
class PairedTest:
    """A paired t-test of method ``a`` against method ``b`` over the same participants."""

    a: str
    b: str
    mean_a: float
    mean_b: float
    t: float
    """t statistic (positive: a > b)."""
    p: float
    """Two-sided p-value."""
    p_bonferroni: float
    """p × number of tests, capped at 1."""
    n: int
    """Participants (pairs of scores)."""


def paired_tests(
    scores: Mapping[str, Sequence[float] | np.ndarray],
    *,
    against: str | None = None,
) -> list[PairedTest]:
    """Paired t-tests with Bonferroni correction (``scipy.stats.ttest_rel``).

    Args:
        scores: method → per-participant scores, all the same length and participant order.
        against: test every other method against this one; None = every pair of methods.

    Returns:
        One test per comparison; the correction multiplies by the number of comparisons.
    """
    from scipy import stats

    names = list(scores)
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in scores.items()}
    lengths = {len(v) for v in arrays.values()}
    if len(lengths) > 1:
        raise ValidationError("paired_tests: every method needs one score per participant")
    if against is not None and against not in arrays:
        raise ValidationError(f"paired_tests: unknown method {against!r}")
    if against is not None:
        comps = [(k, against) for k in names if k != against]
    else:
        comps = [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]
    m = len(comps)
    out = []
    for a, b in comps:
        x, y = arrays[a], arrays[b]
        n = len(x)
        diff = x - y
        if n < 2 or np.allclose(diff, diff[0] if n else 0.0):
            t, p = (0.0, 1.0) if n < 2 or np.allclose(diff, 0) else (np.sign(diff[0]) * np.inf, 0.0)
        else:
            res = stats.ttest_rel(x, y)
            t, p = float(res.statistic), float(res.pvalue)
        out.append(
            PairedTest(
                a,
                b,
                float(x.mean()),
                float(y.mean()),
                float(t),
                float(p),
                float(min(1.0, p * m)),
                n,
            )
        )
    return out


def rm_anova(cells: Mapping[tuple[str, int], Mapping[str, float]]) -> list[dict[str, float | str]]:
    """Two-way repeated-measures ANOVA, algorithm × dimension (``statsmodels`` ``AnovaRM``).

    Args:
        cells: (method, dim) → participant → score. Only participants scored in every cell and
            methods scored at every dim enter (a balanced design); with one dim it is a one-way
            ANOVA over methods.

    Returns:
        One row per effect (``method``, ``dim``, ``method:dim``): ``effect``, ``F``, ``df_num``,
        ``df_den``, ``p``, ``n`` (participants). Empty when fewer than 2 methods or 2
        participants remain.
    """
    import pandas as pd
    from statsmodels.stats.anova import AnovaRM

    dims = sorted({d for _, d in cells})
    methods = [m for m in dict.fromkeys(m for m, _ in cells) if all((m, d) in cells for d in dims)]
    if len(methods) < 2:
        return []
    pids = sorted(set.intersection(*(set(cells[(m, d)]) for m in methods for d in dims)))
    if len(pids) < 2:
        return []
    rows = [
        {"pid": p, "method": m, "dim": str(d), "value": float(cells[(m, d)][p])}
        for m in methods
        for d in dims
        for p in pids
    ]
    within = ["method", "dim"] if len(dims) > 1 else ["method"]
    table = AnovaRM(pd.DataFrame(rows), depvar="value", subject="pid", within=within).fit()
    out: list[dict[str, float | str]] = []
    for effect, r in table.anova_table.iterrows():
        out.append(
            {
                "effect": str(effect),
                "F": float(r["F Value"]),
                "df_num": float(r["Num DF"]),
                "df_den": float(r["Den DF"]),
                "p": float(r["Pr > F"]),
                "n": len(pids),
            }
        )
    return out


def posthoc_tests(
    cells: Mapping[tuple[str, int], Mapping[str, float]],
) -> list[tuple[int, PairedTest]]:
    """After :func:`rm_anova`: at every dim, the best method by mean against every other, paired
    t-tests over the common participants, Bonferroni-corrected by the number of tests in all.

    Returns:
        (dim, test) pairs; ``p_bonferroni`` = p × (all tests, every dim), capped at 1.
    """
    out: list[tuple[int, PairedTest]] = []
    for dim in sorted({d for _, d in cells}):
        scores = {m: v for (m, d), v in cells.items() if d == dim and v}
        if len(scores) < 2:
            continue
        common = sorted(set.intersection(*(set(v) for v in scores.values())))
        if len(common) < 2:
            continue
        arrays = {m: [float(v[p]) for p in common] for m, v in scores.items()}
        best = max(arrays, key=lambda m: float(np.mean(arrays[m])))
        out += [(dim, t) for t in paired_tests(arrays, against=best)]
    m = len(out)
    return [
        (d, PairedTest(t.a, t.b, t.mean_a, t.mean_b, t.t, t.p, float(min(1.0, t.p * m)), t.n))
        for d, t in out
    ]
