"""Samplers for the linear reward's posterior on the unit ball (pure functions).

The target is p(w | data) ∝ 1[‖w‖ ≤ 1] · Π_f P(chosen_f | options_f, w)^{weight_f · temper_f}
with the softmax user model of :mod:`.evidence`. Moves are random-walk Metropolis–Hastings
with a Gaussian proposal preconditioned by the particle (or chain) covariance, run on many
samples at once; a proposal outside the ball is rejected (the prior is uniform on it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kuri_customizer.learning.rewards.evidence import FactorTable

TARGET_ACCEPT = 0.234
"""Optimal acceptance rate of random-walk Metropolis in high dimension (Roberts et al. 1997)."""


def sample_unit_ball(n: int, dim: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform in the d-dimensional unit ball, shape (n, d)."""
    x = rng.standard_normal((n, dim))
    x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)
    r = rng.random(n) ** (1.0 / dim)
    return x * r[:, None]


def proposal_factor(samples: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Cholesky factor (d, d) of the (weighted) sample covariance, with a small jitter."""
    d = samples.shape[1]
    if weights is None:
        weights = np.full(samples.shape[0], 1.0 / samples.shape[0])
    mu = weights @ samples
    centered = samples - mu
    cov = (centered * weights[:, None]).T @ centered
    jitter = 1e-6 * max(float(np.trace(cov)) / d, 1e-12)
    cov += np.eye(d) * jitter
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return np.eye(d) * np.sqrt(max(float(np.trace(cov)) / d, 1e-12))


@dataclass
class MoveStats:
    """What a batch of Metropolis moves did."""

    accept_rate: float
    """Fraction of accepted proposals over all moves and samples."""
    n_moves: int
    """Moves per sample."""


def metropolis_moves(
    samples: np.ndarray,
    log_probs: np.ndarray,
    table: FactorTable,
    effective_weights: np.ndarray,
    *,
    beta: float,
    chol: np.ndarray,
    scale: float,
    n_moves: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, MoveStats]:
    """Random-walk Metropolis moves of every sample, targeting the tempered posterior.

    Args:
        samples: shape (S, d), current points inside the unit ball.
        log_probs: shape (S, F), their per-factor log-probabilities (see
            :meth:`FactorTable.factor_log_probs`).
        table: the factors.
        effective_weights: shape (F,), factor weights times tempering exponents.
        beta: rationality of the user model.
        chol: (d, d) proposal Cholesky factor.
        scale: proposal step multiplier.
        n_moves: moves per sample.
        rng: randomness.

    Returns:
        (samples, log_probs, stats), updated copies.
    """
    w = samples.copy()
    lp = log_probs.copy()
    ll = lp @ effective_weights if lp.shape[1] else np.zeros(w.shape[0])
    accepted = 0
    for _ in range(n_moves):
        prop = w + scale * (rng.standard_normal(w.shape) @ chol.T)
        inside = np.einsum("ij,ij->i", prop, prop) <= 1.0
        idx = np.flatnonzero(inside)
        if idx.size == 0:
            continue
        lp_prop = table.factor_log_probs(prop[idx], beta=beta)
        ll_prop = lp_prop @ effective_weights
        log_u = np.log(rng.random(idx.size))
        ok = log_u < ll_prop - ll[idx]
        acc = idx[ok]
        w[acc] = prop[acc]
        lp[acc] = lp_prop[ok]
        ll[acc] = ll_prop[ok]
        accepted += int(acc.size)
    rate = accepted / max(1, n_moves * w.shape[0])
    return w, lp, MoveStats(rate, n_moves)


MALA_TARGET_ACCEPT = 0.574
"""Optimal acceptance rate of the Metropolis-adjusted Langevin algorithm (Roberts & Rosenthal 1998)."""


def mala_moves(
    samples: np.ndarray,
    table: FactorTable,
    effective_weights: np.ndarray,
    *,
    beta: float,
    chol: np.ndarray,
    step: float,
    n_moves: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, MoveStats]:
    """Preconditioned Metropolis-adjusted Langevin moves targeting the tempered posterior.

    Proposal w' = w + (h/2) Σ ∇log p(w) + √h L z with Σ = L Lᵀ (Roberts & Tweedie 1996;
    Girolami & Calderhead 2011 for the preconditioning), accepted with the Metropolis–Hastings
    ratio; proposals outside the unit ball are rejected (uniform prior on the ball).

    Args:
        samples: shape (S, d), current points inside the unit ball.
        table: the factors.
        effective_weights: shape (F,), factor weights times tempering exponents.
        beta: rationality of the user model.
        chol: (d, d) preconditioner Cholesky factor L.
        step: the step size h.
        n_moves: moves per sample.
        rng: randomness.

    Returns:
        (samples, per-factor log-probabilities (S, F), stats).
    """
    import scipy.linalg

    w = samples.copy()
    a32 = chol.astype(np.float32)
    v = scipy.linalg.solve_triangular(chol, w.T, lower=True).T  # whitened: w = L v
    lp, g_opt = table.log_probs_and_gradient(w, effective_weights, beta=beta, fast=True)
    assert g_opt is not None
    gv = g_opt.astype(np.float32) @ a32  # ∇_v = Lᵀ ∇_w, as row vectors
    ll = lp @ effective_weights
    sq = np.float32(np.sqrt(step))
    half = np.float32(0.5 * step)
    accepted = 0
    for _ in range(n_moves):
        z = rng.standard_normal(v.shape, dtype=np.float32)
        v_prop = v + half * gv + sq * z
        w_prop = (v_prop.astype(np.float32) @ a32.T).astype(np.float64)
        inside = np.einsum("ij,ij->i", w_prop, w_prop) <= 1.0
        idx = np.flatnonzero(inside)
        if idx.size == 0:
            continue
        lp_p, g_p_opt = table.log_probs_and_gradient(
            w_prop[idx], effective_weights, beta=beta, fast=True
        )
        assert g_p_opt is not None
        gv_p = g_p_opt.astype(np.float32) @ a32
        ll_p = lp_p @ effective_weights
        back = v[idx] - v_prop[idx] - half * gv_p
        log_q_fwd = -0.5 * np.einsum("ij,ij->i", z[idx], z[idx])
        log_q_bwd = -np.einsum("ij,ij->i", back, back) / (2.0 * step)
        log_alpha = ll_p - ll[idx] + log_q_bwd - log_q_fwd
        ok = np.log(rng.random(idx.size)) < log_alpha
        acc = idx[ok]
        v[acc] = v_prop[acc]
        w[acc] = w_prop[acc]
        lp[acc] = lp_p[ok]
        gv[acc] = gv_p[ok]
        ll[acc] = ll_p[ok]
        accepted += int(acc.size)
    rate = accepted / max(1, n_moves * w.shape[0])
    return w, lp, MoveStats(rate, n_moves)


def integrated_autocorr_time(x: np.ndarray) -> float:
    """Integrated autocorrelation time of chains, shape (T, C) (Sokal's adaptive window).

    Returns:
        τ ≥ 1; the effective sample size of the C·T values is C·T / τ.
    """
    t, _ = x.shape
    xc = x - x.mean(axis=0, keepdims=True)
    n = 1 << int(np.ceil(np.log2(2 * t)))
    f = np.fft.rfft(xc, n=n, axis=0)
    acf = np.fft.irfft(f * np.conj(f), n=n, axis=0)[:t].mean(axis=1)
    if acf[0] <= 0:
        return 1.0
    acf /= acf[0]
    tau = 1.0
    for m in range(1, t):
        tau = 1.0 + 2.0 * float(np.sum(acf[1 : m + 1]))
        if m >= 5 * tau:
            break
    return max(tau, 1.0)


@dataclass(frozen=True)
class GoldStandard:
    """A long-run MCMC estimate of the exact posterior."""

    alignment: float
    """Mean over all kept samples of cos(w_true, w)."""
    effective_samples: float
    """Effective sample size of the cosine statistic (C·T / τ)."""
    tau: float
    """Integrated autocorrelation time (moves) of the cosine statistic."""
    accept_rate: float
    """Metropolis acceptance rate during sampling."""
    samples: np.ndarray
    """Shape (C, d): the chains' final states."""


def gold_standard_alignment(
    table: FactorTable,
    w_true: np.ndarray,
    *,
    beta: float,
    rng: np.random.Generator,
    n_chains: int = 2000,
    burn_in: int = 500,
    n_steps: int = 2000,
    init: np.ndarray | None = None,
) -> GoldStandard:
    """Alignment of the exact posterior, by many long random-walk Metropolis chains.

    Chains start from ``init`` (e.g. an SMC posterior) or the prior, adapt the proposal
    covariance and step during burn-in, then run ``n_steps`` fixed-kernel moves recording
    cos(w_true, w) after each. Slow (seconds to minutes): for benchmarks, not the app.
    """
    dim = table.dim
    w = init.copy() if init is not None else sample_unit_ball(n_chains, dim, rng)
    n_chains = w.shape[0]
    eff = table.weights.copy()
    lp = table.factor_log_probs(w, beta=beta)
    scale = 2.38 / np.sqrt(dim)
    chol = proposal_factor(w)
    for _ in range(max(1, burn_in // 25)):
        w, lp, st = metropolis_moves(
            w, lp, table, eff, beta=beta, chol=chol, scale=scale, n_moves=25, rng=rng
        )
        scale *= float(np.exp(2.0 * (st.accept_rate - TARGET_ACCEPT)))
        chol = proposal_factor(w)
    unit = w_true / np.linalg.norm(w_true)
    trace = np.empty((n_steps, n_chains))
    acc = 0.0
    for t in range(n_steps):
        w, lp, st = metropolis_moves(
            w, lp, table, eff, beta=beta, chol=chol, scale=scale, n_moves=1, rng=rng
        )
        acc += st.accept_rate
        trace[t] = (w @ unit) / np.maximum(np.linalg.norm(w, axis=1), 1e-300)
    tau = integrated_autocorr_time(trace)
    return GoldStandard(
        alignment=float(trace.mean()),
        effective_samples=float(n_steps * n_chains / tau),
        tau=tau,
        accept_rate=acc / n_steps,
        samples=w,
    )
