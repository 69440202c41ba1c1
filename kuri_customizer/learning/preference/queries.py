"""Active query selection: which options to show in the next quick choice.

The acquisition is the expected information gain of the answer about the reward
(Bıyık, Palan, Landolfi, Losey, Sadigh, "Asking Easy Questions: A User-Friendly Approach to
Active Reward Learning", CoRL 2019, eq. 5), estimated with M posterior draws w_1..w_M:

    IG(Q) = H(answer | Q) − E_w H(answer | Q, w)
          ≈ (1/M) Σ_m Σ_a p_ma · log( p_ma / p̄_a ),   p̄_a = (1/M) Σ_m p_ma,

where p_ma = P(answer a | Q, w_m) is the softmax user model (an option, or "none of these"
whose reward is minus the mean of the options', as in the CLEA study). The candidate pool is
drawn from the whole library (default 500 items: the current best by expected reward plus a
uniform sample of the rest) and searched with random restarts + coordinate ascent over k-sets
(each sweep replaces one slot by the best item of the pool), far cheaper than APReL's exhaustive
search over all subsets.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import combinations
from typing import Any, Protocol

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.rewards._threads import single_blas_thread


class RewardBelief(Protocol):
    """What query selection needs from a reward model."""

    def reward_samples(self, features: np.ndarray) -> np.ndarray:
        """β·R of every row (N, d) under posterior draws, shape (M, N)."""
        ...

    def expected_reward(self, features: np.ndarray) -> np.ndarray:
        """Posterior mean reward per row, shape (N,)."""
        ...


def information_gain(utilities: np.ndarray, *, none_option: bool = True) -> np.ndarray:
    """Expected information gain of queries, in nats.

    Args:
        utilities: shape (Q, M, k): β·R of each of the k options of Q queries under M draws.
        none_option: add "none of these" (utility = −mean of the options').

    Returns:
        Shape (Q,): IG ≥ 0 (Bıyık et al. 2019).
    """
    u = np.asarray(utilities, dtype=np.float64)
    return _information_gain([u[:, :, j] for j in range(u.shape[2])], none_option=none_option)


def _information_gain(options: list[np.ndarray], *, none_option: bool) -> np.ndarray:
    """IG from per-option utility arrays, each broadcastable to (Q, M); returns (Q,)."""
    opts = list(options)
    if none_option:
        total = opts[0]
        for o in opts[1:]:
            total = total + o
        opts.append(-total / len(opts))
    m = opts[0]
    for o in opts[1:]:
        m = np.maximum(m, o)
    es = [np.exp(o - m) for o in opts]
    z = es[0]
    for e in es[1:]:
        z = z + e
    log_z = np.log(z) + m
    ig = None
    for o, e in zip(opts, es, strict=True):
        p = e / z
        logp = o - log_z
        pbar = p.mean(axis=-1, keepdims=True)
        term = (p * (logp - np.log(np.maximum(pbar, 1e-300)))).mean(axis=-1)
        ig = term if ig is None else ig + term
    assert ig is not None
    return np.maximum(ig, 0.0)


def candidate_pool(
    belief: RewardBelief,
    features: np.ndarray,
    *,
    pool_size: int,
    n_top: int,
    rng: np.random.Generator,
    exclude: np.ndarray | None = None,
    scores: np.ndarray | None = None,
) -> np.ndarray:
    """Indices of the candidate pool: ``n_top`` best by ``scores`` (default: the expected
    reward) + uniform rest."""
    n = features.shape[0]
    allowed = np.ones(n, dtype=bool)
    if exclude is not None and len(exclude):
        allowed[np.asarray(exclude, dtype=np.int64)] = False
    ids = np.flatnonzero(allowed)
    if ids.size <= pool_size:
        return ids
    n_top = min(n_top, pool_size)
    rank = belief.expected_reward(features[ids]) if scores is None else np.asarray(scores)[ids]
    top = ids[np.argsort(-rank, kind="stable")[:n_top]] if n_top else ids[:0]
    rest = np.setdiff1d(ids, top, assume_unique=True)
    extra = rng.choice(rest, pool_size - top.size, replace=False)
    return np.concatenate([top, extra])


def select_query(
    belief: RewardBelief,
    features: np.ndarray,
    *,
    k: int = 3,
    pool_size: int = 500,
    rng: np.random.Generator,
    n_samples: int = 64,
    n_top: int = 50,
    n_restarts: int = 2,
    max_sweeps: int = 3,
    none_option: bool = True,
    exclude: np.ndarray | None = None,
    scores: np.ndarray | None = None,
) -> np.ndarray:
    """The k options whose answer is expected to tell the most about the reward.

    Args:
        belief: a reward model with ``reward_samples`` (e.g. LinearBayesReward, NeuralReward).
        features: shape (N, d), the whole library's features.
        k: options per query.
        pool_size: candidates considered (≥ 500 recommended; all items if fewer).
        rng: randomness (pool, restarts, posterior thinning).
        n_samples: posterior draws used for the IG estimate.
        n_top: pool slots given to the current best items (the rest is uniform).
        n_restarts: random starting k-sets for coordinate ascent.
        max_sweeps: coordinate-ascent sweeps per start.
        none_option: the query offers "none of these".
        exclude: indices never to show (e.g. rejected items).
        scores: shape (N,), what the ``n_top`` slots are chosen by (default: the expected
            reward; the Suggester passes its ordering, the signal's prior before evidence).

    Returns:
        Shape (k,): indices into ``features``, distinct.
    """
    f = np.asarray(features, dtype=np.float64)
    if f.ndim != 2:
        raise ValidationError(f"features: expected shape (N, d), got {f.shape}")
    with single_blas_thread():
        return _select(
            belief,
            f,
            k=k,
            pool_size=pool_size,
            rng=rng,
            n_samples=n_samples,
            n_top=n_top,
            n_restarts=n_restarts,
            max_sweeps=max_sweeps,
            none_option=none_option,
            exclude=exclude,
            scores=scores,
        )


def _select(
    belief: RewardBelief,
    f: np.ndarray,
    *,
    k: int,
    pool_size: int,
    rng: np.random.Generator,
    n_samples: int,
    n_top: int,
    n_restarts: int,
    max_sweeps: int,
    none_option: bool,
    exclude: np.ndarray | None,
    scores: np.ndarray | None = None,
) -> np.ndarray:
    pool = candidate_pool(
        belief, f, pool_size=pool_size, n_top=n_top, rng=rng, exclude=exclude, scores=scores
    )
    if pool.size < k:
        raise ValidationError(f"select_query: need at least k={k} candidates, got {pool.size}")
    u_all = np.asarray(belief.reward_samples(f[pool]), dtype=np.float64)  # (M, P)
    if u_all.shape[0] > n_samples:
        u_all = u_all[rng.choice(u_all.shape[0], n_samples, replace=False)]
    best_local = search_query(
        u_all, k=k, rng=rng, n_restarts=n_restarts, max_sweeps=max_sweeps, none_option=none_option
    )
    return pool[best_local]


class _Pool:
    """Per-item terms of the softmax for fast IG: with s_m the pool's max utility per draw,
    A = exp(u − s) and C = exp(−(u + s)/k), so that for a k-set the options' terms are A_j
    and the none-option's (reward −mean) is Π_j C_j: one log per candidate, no exp."""

    def __init__(self, ut: np.ndarray, k: int) -> None:
        s = ut.max(axis=0, keepdims=True)  # (1, M)
        self.log_a = ut - s
        self.a = np.exp(self.log_a)
        self.log_c = -(ut + s) / k
        self.c = np.exp(self.log_c)

    def ig(self, members: list[np.ndarray | int], *, none_option: bool) -> np.ndarray:
        """IG of sets whose j-th member is an item index or an index array (Q,)."""
        a = [self.a[m] for m in members]
        la = [self.log_a[m] for m in members]
        z = a[0]
        for x in a[1:]:
            z = z + x
        terms_p, terms_lp = list(a), list(la)
        if none_option:
            c = self.c[members[0]]
            lc = self.log_c[members[0]]
            for m in members[1:]:
                c = c * self.c[m]
                lc = lc + self.log_c[m]
            z = z + c
            terms_p.append(c)
            terms_lp.append(lc)
        log_z = np.log(z)
        total = None
        for pa, lpa in zip(terms_p, terms_lp, strict=True):
            p = pa / z
            pbar = p.mean(axis=-1, keepdims=True)
            t = (p * (lpa - log_z - np.log(np.maximum(pbar, 1e-300)))).mean(axis=-1)
            total = t if total is None else total + t
        assert total is not None
        return np.maximum(np.atleast_1d(total), 0.0)


def search_query(
    utilities: np.ndarray,
    *,
    k: int,
    rng: np.random.Generator,
    n_restarts: int = 2,
    max_sweeps: int = 3,
    none_option: bool = True,
) -> np.ndarray:
    """Coordinate ascent on IG over k-subsets of a pool.

    Args:
        utilities: shape (M, P): β·R of the P pool items under M draws.

    Returns:
        Shape (k,): the best k-set found (pool indices).
    """
    _, p = utilities.shape
    ut = np.ascontiguousarray(utilities.T)  # (P, M)
    if np.max(np.abs(ut)) > 200.0:  # exp() could overflow: exact log-space path
        return _search(
            lambda mem: _information_gain([ut[m] for m in mem], none_option=none_option),
            p,
            k,
            rng,
            n_restarts,
            max_sweeps,
        )
    pool = _Pool(ut, k)
    return _search(
        lambda mem: pool.ig(mem, none_option=none_option), p, k, rng, n_restarts, max_sweeps
    )


def _search(
    ig_of: Callable[[list[Any]], np.ndarray],
    p: int,
    k: int,
    rng: np.random.Generator,
    n_restarts: int,
    max_sweeps: int,
) -> np.ndarray:
    n_init = 256
    inits = np.stack([rng.choice(p, k, replace=False) for _ in range(n_init)])
    ig0 = ig_of([inits[:, j] for j in range(k)])
    starts = inits[np.argsort(-ig0)[: max(1, n_restarts)]]
    best_set, best_ig = starts[0].copy(), float(ig0.max())
    everyone = np.arange(p)
    for start in starts:
        cur = start.copy()
        cur_ig = float(ig_of([np.array([c]) for c in cur])[0])
        for _ in range(max_sweeps):
            improved = False
            for slot in range(k):
                members: list[Any] = [np.array([c]) for c in cur]
                members[slot] = everyone
                ig = ig_of(members)
                ig[np.delete(cur, slot)] = -np.inf
                j = int(np.argmax(ig))
                if ig[j] > cur_ig + 1e-12:
                    cur[slot], cur_ig, improved = j, float(ig[j]), True
            if not improved:
                break
        if cur_ig > best_ig:
            best_set, best_ig = cur.copy(), cur_ig
    return best_set


def exhaustive_query(
    utilities: np.ndarray, *, k: int, none_option: bool = True
) -> tuple[np.ndarray, float]:
    """The IG-optimal k-set by trying every subset (for tests on small pools).

    Args:
        utilities: shape (M, P).

    Returns:
        (best k-set (k,), its IG).
    """
    sets = np.array(list(combinations(range(utilities.shape[1]), k)))
    ig = information_gain(utilities.T[sets].transpose(0, 2, 1), none_option=none_option)
    j = int(np.argmax(ig))
    return sets[j], float(ig[j])
