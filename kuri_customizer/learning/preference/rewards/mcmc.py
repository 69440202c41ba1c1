"""Samplers for the linear reward's posterior on the unit ball (pure functions).

The target is p(w | data) ∝ 1[‖w‖ ≤ 1] · Π_f P(chosen_f | options_f, w)^{weight_f · temper_f}
with the softmax user model of :mod:`.evidence`. Moves are preconditioned
Metropolis-adjusted Langevin (MALA; Roberts & Tweedie 1996) steps run on many samples at
once, in Gaussian coordinates v ~ N(0, I) that map exactly onto the uniform ball, so no move
ever has to be rejected for leaving the ball. Also here: the autocorrelation time of chains
and the long-run "gold standard" estimate the benchmark compares the SMC posterior against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.special import gammainc, gammaincinv, gammaln

from kuri_customizer.learning.preference.rewards.evidence import FactorTable

MALA_TARGET_ACCEPT = 0.574
"""Optimal acceptance rate of MALA in high dimension (Roberts & Rosenthal 1998)."""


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
    centered = (samples - mu).astype(np.float32)  # a preconditioner: float32 is plenty
    cov = ((centered * weights[:, None].astype(np.float32)).T @ centered).astype(np.float64)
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
    burn_in: int = 300,
    n_steps: int = 1000,
) -> GoldStandard:
    """Alignment of the exact posterior, by many long MCMC chains (for benchmarks).

    ``n_chains`` chains start from the prior (independent of any SMC run) and run
    preconditioned MALA in the Gaussian coordinates of the ball (:func:`gaussian_mala_moves`):
    ``burn_in`` moves adapting the step and the preconditioner (chain covariance), then
    ``n_steps`` fixed-kernel moves, recording cos(w_true, w) after each. The effective sample
    size of that statistic is n_chains·n_steps/τ (τ its integrated autocorrelation time).
    Slow (minutes at d = 128): for benchmarks, not the app.
    """
    from kuri_customizer.learning.preference.rewards._threads import single_blas_thread

    dim = table.dim
    v = rng.standard_normal((n_chains, dim))
    eff = table.weights.copy()
    step = 0.5
    unit = w_true / np.linalg.norm(w_true)
    trace = np.empty((n_steps, n_chains))
    total = 0.0
    with single_blas_thread():
        chol = proposal_factor(v)
        for _ in range(max(1, burn_in // 10)):
            v, _, _, _, st = gaussian_mala_moves(
                v, table, eff, beta=beta, chol=chol, step=step, n_moves=10, rng=rng
            )
            step = float(
                np.clip(step * np.exp(2.0 * (st.accept_rate - MALA_TARGET_ACCEPT)), 1e-4, 4.0)
            )
            chol = proposal_factor(v)
        for t in range(n_steps):
            v, w, _, _, st = gaussian_mala_moves(
                v, table, eff, beta=beta, chol=chol, step=step, n_moves=1, rng=rng
            )
            total += st.accept_rate
            trace[t] = (w @ unit) / np.maximum(np.linalg.norm(w, axis=1), 1e-300)
    tau = integrated_autocorr_time(trace)
    return GoldStandard(
        alignment=float(trace.mean()),
        effective_samples=float(n_steps * n_chains / tau),
        tau=tau,
        accept_rate=total / max(n_steps, 1),
        samples=ball_from_gaussian(v)[0],
    )


# ----------------------------------------------------------------------------------------
# Gaussian reparameterization of the uniform ball: v ~ N(0, I) ↦ w = r(|v|) v/|v| with
# r(s) = P(d/2, s²/2)^{1/d} (P the regularized lower incomplete gamma, i.e. the χ²_d CDF),
# so w is exactly uniform on the unit ball. In v the prior is a standard normal and the
# target is smooth on all of R^d: no boundary for the moves to bump into.


def ball_from_gaussian(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map v (S, d) to the ball; returns (w (S, d), r (S,), s = |v| (S,))."""
    d = v.shape[1]
    s = np.maximum(np.linalg.norm(v, axis=1), 1e-300)
    p = gammainc(d / 2.0, 0.5 * s * s)
    r = np.power(np.clip(p, 0.0, 1.0), 1.0 / d)
    r = np.minimum(r, 1.0 - 1e-15)
    return v * (r / s)[:, None], r, s


def gaussian_from_ball(w: np.ndarray) -> np.ndarray:
    """Inverse of :func:`ball_from_gaussian` for points strictly inside the ball."""
    d = w.shape[1]
    r = np.clip(np.linalg.norm(w, axis=1), 1e-300, 1.0 - 1e-15)
    s = np.sqrt(2.0 * gammaincinv(d / 2.0, np.power(r, d)))
    return w * (s / r)[:, None]


def _radius_derivative(r: np.ndarray, s: np.ndarray, d: int) -> np.ndarray:
    """dr/ds of r(s) = P(d/2, s²/2)^{1/d}, computed in log space."""
    log_pdf = (d - 1) * np.log(s) - 0.5 * s * s - (d / 2.0 - 1.0) * np.log(2.0) - gammaln(d / 2.0)
    log_p = d * np.log(np.maximum(r, 1e-300))
    return (r / d) * np.exp(np.minimum(log_pdf - log_p, 700.0))


def _in_v(
    v: np.ndarray, r: np.ndarray, s: np.ndarray, lp: np.ndarray, g: np.ndarray, eff: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(log target, gradient in v) of N(0, I)·L(w(v)) from the log-likelihood's per-factor
    log-probs ``lp`` and gradient ``g`` with respect to w at w(v) (r = |w|, s = |v|)."""
    # chain rule through w = (r(s)/s)·v, s = |v|: ∇_v = a·g + b·v with a = r/s and
    # b = (r'(s) − a)(g·v)/s² − 1 (the −1 is the N(0, I) prior's gradient)
    a = r / s
    b = (_radius_derivative(r, s, v.shape[1]) - a) * (np.einsum("ij,ij->i", g, v) / (s * s)) - 1.0
    grad = a[:, None] * g + b[:, None] * v
    logt = lp @ eff - 0.5 * (s * s)
    return logt, grad


def _target_v(
    v: np.ndarray, table: FactorTable, eff: np.ndarray, beta: float, *, fast: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(w, per-factor log-probs, log target, gradient in v, gradient in w) of N(0, I)·L(w(v))."""
    w, r, s = ball_from_gaussian(v)
    lp, g = table.log_probs_and_gradient(w, eff, beta=beta, fast=fast)
    assert g is not None
    logt, grad = _in_v(v, r, s, lp, g, eff)
    return w, lp, logt, grad, g


def gaussian_mala_moves(
    v: np.ndarray,
    table: FactorTable,
    effective_weights: np.ndarray,
    *,
    beta: float,
    chol: np.ndarray,
    step: float,
    n_moves: int,
    rng: np.random.Generator,
    keep_path: bool = False,
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, MoveStats]:
    """Preconditioned MALA in the Gaussian coordinates v of the ball (see above).

    Args:
        v: shape (S, d), current Gaussian coordinates.
        table: the factors.
        effective_weights: shape (F,), factor weights times tempering exponents.
        beta: rationality.
        chol: (d, d) preconditioner (Cholesky factor of the covariance of v).
        step: step size h.
        n_moves: moves per sample.
        rng: randomness.
        keep_path: return every state of every chain, start included (for waste-free SMC),
            instead of only the last: arrays of (n_moves + 1)·S rows, state-major.
        start: (w, per-factor log-probs, log-likelihood gradient in w) of ``v`` under
            ``effective_weights``, when the caller knows them (one evaluation of every
            factor fewer); computed when None.

    Returns:
        (v, w = ball_from_gaussian(v), per-factor log-probs (S, F), log-likelihood gradient
        in w (S, d) under ``effective_weights``, stats), with (n_moves + 1)·S rows when
        ``keep_path``.
    """
    eff = effective_weights
    n, d = v.shape
    # the preconditioner's products in float32: twice as fast, casts included (it only has
    # to be the same map for the forward and the backward proposal, and it is)
    lt = chol.astype(np.float32)
    # whitened coordinates x = L⁻¹ v: the preconditioned proposal is isotropic in x
    x = scipy.linalg.solve_triangular(chol, v.T, lower=True).T
    v = v.copy()
    if start is None:
        w, lp, logt, grad, g = _target_v(v, table, eff, beta)
    else:
        w, lp, g = (np.array(a, dtype=np.float64) for a in start)
        s = np.maximum(np.sqrt(np.einsum("ij,ij->i", v, v)), 1e-300)
        logt, grad = _in_v(v, np.sqrt(np.einsum("ij,ij->i", w, w)), s, lp, g, eff)
    gx = (grad.astype(lt.dtype, copy=False) @ lt).astype(np.float64, copy=False)  # ∇_x = Lᵀ∇_v
    sq, half = np.sqrt(step), 0.5 * step
    accepted = 0
    n_states = n_moves + 1 if keep_path else 1
    path_v = np.empty((n_states, n, d))
    path_w = np.empty((n_states, n, d))
    path_lp = np.empty((n_states, n, lp.shape[1]))
    path_g = np.empty((n_states, n, d))
    for t in range(n_moves):
        if keep_path:
            path_v[t], path_w[t], path_lp[t], path_g[t] = v, w, lp, g
        z = rng.standard_normal(x.shape)
        x_p = x + half * gx + sq * z
        v_p = (x_p.astype(lt.dtype, copy=False) @ lt.T).astype(np.float64, copy=False)
        w_p, lp_p, logt_p, grad_p, g_p = _target_v(v_p, table, eff, beta)
        gx_p = (grad_p.astype(lt.dtype, copy=False) @ lt).astype(np.float64, copy=False)
        back = x - x_p
        back -= half * gx_p
        log_alpha = logt_p - logt
        log_alpha += 0.5 * np.einsum("ij,ij->i", z, z) - np.einsum("ij,ij->i", back, back) / (
            2.0 * step
        )
        ok = np.log(rng.random(n)) < log_alpha
        x[ok], v[ok], w[ok], lp[ok], logt[ok], gx[ok], g[ok] = (
            x_p[ok],
            v_p[ok],
            w_p[ok],
            lp_p[ok],
            logt_p[ok],
            gx_p[ok],
            g_p[ok],
        )
        accepted += int(ok.sum())
    stats = MoveStats(accepted / max(1, n_moves * n), n_moves)
    if keep_path:
        path_v[-1], path_w[-1], path_lp[-1], path_g[-1] = v, w, lp, g
        return (
            path_v.reshape(-1, d),
            path_w.reshape(-1, d),
            path_lp.reshape(n_states * n, -1),
            path_g.reshape(-1, d),
            stats,
        )
    return v, w, lp, g, stats
