"""Linear Bayesian reward R(ξ) = w·Φ(ξ) with a sequential Monte-Carlo posterior.

Prior: w uniform on the unit ball of R^d. Likelihood: the softmax (Boltzmann) user of
:mod:`.evidence` with rationality β. The posterior is a cloud of N weighted particles updated
by sequential Monte Carlo (Chopin 2002; Del Moral et al. 2006):

1. each new answer reweights the particles by its likelihood — tempered when one update
   carries a lot of evidence, so the effective sample size never falls below a threshold;
2. when the effective sample size falls below ``ess_threshold·N`` the cloud is rejuvenated
   by *waste-free* resample-move (Dau & Chopin 2022, "Waste-free sequential Monte Carlo",
   JRSS-B 84(1)): M = N/P ancestors are resampled (systematic) and each runs a Markov chain
   of P − 1 Metropolis-adjusted Langevin moves that target the *exact* posterior given every
   answer so far; all N = M·P states of the chains, starts included, become the new
   particles. That costs about (P − 1)/P of one move of the whole cloud, where classic
   resample-move (``chain_length=1``) moves every particle ``n_moves`` times: at d = 128
   the default (768 particles as 128 chains of 6) matches a long-run MCMC posterior as well
   as classic resample-move with 512 particles × 6 moves, at about a third of the cost per
   update (``benchmarks/bench_preference.py``).

The moves run in Gaussian coordinates v ~ N(0, I) that map exactly onto the uniform ball
(:func:`.mcmc.ball_from_gaussian`), so they never bump into the ball's boundary; the
preconditioner is the particles' covariance. (In v the chains decorrelate about 7× faster
than MALA on w itself at d = 128.)

An update that has to temper in several rounds (rare: a sharp answer against a wide cloud)
can leave its rounds after the first for later (``update(..., max_moves=1)``): the posterior
then answers from the cloud as the first round left it, reweighted by the rest of the new
evidence (an importance-weighted estimate of the same posterior, with a lower effective
sample size), until :meth:`LinearBayesReward.settle` runs the remaining rounds — exactly the
moves an undeferred update would have run, with the same random draws, so the particles after
``settle`` are the same either way (the app settles after the answer has been shown).

Unlike a fixed set of prior samples (the CLEA study's 10,000), the particles follow the
posterior as it shrinks, so the estimate stays accurate at d = 128. Every likelihood is
computed in log space.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.rewards._threads import single_blas_thread
from kuri_customizer.learning.preference.rewards.evidence import (
    ChoiceFactor,
    Evidence,
    FactorTable,
    factors_of,
    logsumexp_rows,
)
from kuri_customizer.learning.preference.rewards.mcmc import (
    MALA_TARGET_ACCEPT,
    ball_from_gaussian,
    gaussian_from_ball,
    gaussian_mala_moves,
    proposal_factor,
)

FORMAT = "kuri-linear-bayes-reward/1"
_MAX_TEMPER_ROUNDS = 64


def _systematic_resample(weights: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    positions = (rng.random() + np.arange(n)) / n
    cum = np.cumsum(weights)
    cum[-1] = 1.0
    return np.searchsorted(cum, positions)


@dataclass
class _Tempering:
    """An update in progress: the new factors' likelihood tempered in so far."""

    n_old: int
    """How many factors the posterior held before the update (the new ones follow)."""
    weights: np.ndarray
    """(F_new,) the new factors' own weights."""
    temper: float = 0.0
    """The exponent of the new factors' likelihood in the particles' weights so far."""
    rounds: int = 0
    """Tempering steps taken."""
    move_due: bool = False
    """A resample-move at ``temper`` is due before the next step."""


class LinearBayesReward:
    """Posterior over a linear reward's weights, kept as SMC particles.

    Args:
        dim: feature dimension d.
        n_particles: number of particles N.
        rng: randomness (resampling, moves, prior draws).
        beta: rationality of the softmax user model.
        ess_threshold: resample when the effective sample size drops below this·N.
        n_moves: Metropolis moves per particle in classic resample-move
            (``chain_length=1``) and the default of :meth:`rejuvenate`.
        chain_length: P, the length of each waste-free chain (N/P chains, rounded up;
            1 = classic resample-move).
    """

    def __init__(
        self,
        dim: int,
        *,
        n_particles: int = 768,
        rng: np.random.Generator,
        beta: float = 20.0,
        ess_threshold: float = 0.5,
        n_moves: int = 6,
        chain_length: int = 6,
    ) -> None:
        if dim < 1:
            raise ValidationError(f"dim: expected ≥ 1, got {dim}")
        if n_particles < 2:
            raise ValidationError(f"n_particles: expected ≥ 2, got {n_particles}")
        if not np.isfinite(beta) or beta <= 0:
            raise ValidationError(f"beta: expected a positive number, got {beta}")
        if not 0.0 < ess_threshold <= 1.0:
            raise ValidationError(f"ess_threshold: expected (0, 1], got {ess_threshold}")
        if not 1 <= chain_length <= n_particles:
            raise ValidationError(
                f"chain_length: expected 1 ≤ chain_length ≤ n_particles ({n_particles}), "
                f"got {chain_length}"
            )
        self.dim = int(dim)
        self.n_particles = int(n_particles)
        self.beta = float(beta)
        self.ess_threshold = float(ess_threshold)
        self.n_moves = int(n_moves)
        self.chain_length = int(chain_length)
        self._rng = rng
        # particles live in Gaussian coordinates v (prior N(0, I)); w = ball_from_gaussian(v)
        self._v = rng.standard_normal((self.n_particles, self.dim))
        self._w = ball_from_gaussian(self._v)[0]
        self._logw = np.zeros(self.n_particles)
        self._table = FactorTable(self.dim)
        self._lp = np.zeros((self.n_particles, 0))
        # the log-likelihood's gradient in w at each particle, under the factor weights
        # ``_grad_eff`` (the last moves' target): the next chains start from it plus the
        # gradient of the factors whose weight changed since, instead of evaluating all
        self._grad: np.ndarray | None = None
        self._grad_eff = np.zeros(0)
        self._scale = 0.5
        self._job: _Tempering | None = None
        self.n_resamples = 0
        """How many resample-move steps ran so far."""
        self.last_accept_rate = float("nan")
        """Acceptance rate of the last batch of Metropolis moves."""

    # ----------------------------------------------------------------- posterior state
    @property
    def samples(self) -> np.ndarray:
        """Shape (N, d): the particles (weighted by :attr:`weights`)."""
        return self._w

    @property
    def weights(self) -> np.ndarray:
        """Shape (N,): normalized particle weights (sum to 1), given every answer (while an
        update is :attr:`pending`, the rest of its evidence is in them as a reweight)."""
        job = self._job
        if job is None:
            return self._own_weights()
        ll_new = self._lp[:, job.n_old :] @ job.weights
        logw = self._logw + (1.0 - job.temper) * ll_new
        return np.exp(logw - logsumexp_rows(logw, axis=0))

    def _own_weights(self) -> np.ndarray:
        """The particles' weights as the tempering left them (what the moves work on)."""
        return np.exp(self._logw - logsumexp_rows(self._logw, axis=0))

    @property
    def ess(self) -> float:
        """Effective sample size 1 / Σ weight² (of :attr:`weights`)."""
        wt = self.weights
        return float(1.0 / np.sum(wt * wt))

    @property
    def pending(self) -> bool:
        """Whether an update left resample-moves for :meth:`settle` (``max_moves``)."""
        return self._job is not None

    @property
    def mean_w(self) -> np.ndarray:
        """Shape (d,): posterior mean of w."""
        return self.weights @ self._w

    @property
    def cov_w(self) -> np.ndarray:
        """Shape (d, d): posterior covariance of w."""
        wt = self.weights
        c = self._w - wt @ self._w
        return (c * wt[:, None]).T @ c

    @property
    def n_factors(self) -> int:
        """How many choice factors the posterior conditions on."""
        return self._table.n_factors

    # --------------------------------------------------------------------- scoring
    def _check_features(self, features: np.ndarray) -> np.ndarray:
        f = np.asarray(features, dtype=np.float64)
        if f.ndim == 1:
            f = f[None, :]
        if f.ndim != 2 or f.shape[1] != self.dim:
            raise ValidationError(f"features: expected shape (N, {self.dim}), got {f.shape}")
        return f

    def expected_reward(self, features: np.ndarray) -> np.ndarray:
        """Posterior mean of R for each row of ``features`` (N, d) → (N,) (= mean_w·Φ)."""
        return self._check_features(features) @ self.mean_w

    def uncertainty(self, features: np.ndarray) -> np.ndarray:
        """Posterior standard deviation of R for each row (N, d) → (N,): √(Φᵀ Σ_w Φ)."""
        f = self._check_features(features)
        var = np.einsum("ij,ij->i", f @ self.cov_w, f)
        return np.sqrt(np.maximum(var, 0.0))

    def reward_samples(self, features: np.ndarray, *, n: int | None = None) -> np.ndarray:
        """β·R of each row under ``n`` equally weighted posterior draws, shape (n, N).

        The draws are a systematic resample of the particles (deterministic given the
        weights), so query selection sees the posterior, not the raw weighted cloud.
        """
        f = self._check_features(features)
        return self.beta * (self.posterior_draws(n=n) @ f.T)

    def posterior_draws(self, *, n: int | None = None) -> np.ndarray:
        """Shape (n, d): equally weighted draws (systematic resample; default n = N)."""
        n = self.n_particles if n is None else int(n)
        wt = self.weights
        positions = (0.5 + np.arange(n)) / n
        cum = np.cumsum(wt)
        cum[-1] = 1.0
        return self._w[np.searchsorted(cum, positions)]

    def alignment(self, w_true: np.ndarray) -> float:
        """Posterior mean of cos(w_true, w) (Sadigh et al. 2017; Bıyık et al. 2019)."""
        t = np.asarray(w_true, dtype=np.float64).reshape(-1)
        if t.shape[0] != self.dim:
            raise ValidationError(f"w_true: expected dimension {self.dim}, got {t.shape[0]}")
        tn = np.linalg.norm(t)
        if tn == 0 or not np.isfinite(tn):
            raise ValidationError("w_true: expected a finite non-zero vector")
        cos = (self._w @ t) / (np.maximum(np.linalg.norm(self._w, axis=1), 1e-300) * tn)
        return float(self.weights @ cos)

    # ---------------------------------------------------------------------- update
    def update(
        self, evidence: Evidence | Iterable[Evidence], *, max_moves: int | None = None
    ) -> None:
        """Condition the posterior on new evidence (one item or several at once).

        Args:
            evidence: the new answers.
            max_moves: run at most this many resample-moves now and leave the rest of the
                tempering to :meth:`settle` (None: all of them; see the module docstring).
        """
        self.update_factors(factors_of(evidence), max_moves=max_moves)

    def update_factors(self, factors: list[ChoiceFactor], *, max_moves: int | None = None) -> None:
        """Condition on raw choice factors (see :class:`ChoiceFactor`, and :meth:`update`)."""
        if max_moves is not None and max_moves < 1:
            raise ValidationError(f"max_moves: expected ≥ 1 or None, got {max_moves}")
        if not factors:
            return
        with single_blas_thread():
            self._settle()
            new = self._table.extend(factors)
            self._lp = np.hstack([self._lp, new.factor_log_probs(self._w, beta=self.beta)])
            self._job = _Tempering(self._table.n_factors - new.n_factors, new.weights.copy())
            self._temper(max_moves)

    def settle(self) -> bool:
        """Run the resample-moves an update left (:attr:`pending`); True when there were."""
        if self._job is None:
            return False
        with single_blas_thread():
            self._settle()
        return True

    def _settle(self) -> None:
        if self._job is not None:
            self._temper(None)

    def _temper(self, max_moves: int | None) -> None:
        """Go on with the update in progress: reweight the particles by the new factors'
        likelihood in tempered steps, each keeping the effective sample size above the
        threshold, with a resample-move after each step that needs one; stop before the
        move past ``max_moves`` (the update stays :attr:`pending`)."""
        job = self._job
        assert job is not None
        moves = 0
        while True:
            if job.move_due:
                if max_moves is not None and moves >= max_moves:
                    return
                eff = self._table.weights.copy()
                eff[job.n_old :] *= job.temper
                self._resample_move(eff)
                moves += 1
                job.move_due = False
            if job.temper >= 1.0:
                break
            ll_new = self._lp[:, job.n_old :] @ job.weights
            job.rounds += 1
            step = (
                1.0 if job.rounds >= _MAX_TEMPER_ROUNDS else self._next_temper(ll_new, job.temper)
            )
            self._logw = self._logw + (step - job.temper) * ll_new
            job.temper = step
            self._logw -= logsumexp_rows(self._logw, axis=0)
            wt = self._own_weights()
            ess = 1.0 / float(np.sum(wt * wt))
            job.move_due = ess < self.ess_threshold * self.n_particles or step < 1.0
        self._job = None

    def _next_temper(self, ll_new: np.ndarray, current: float) -> float:
        """Largest exponent ≤ 1 keeping the ESS above the threshold (bisection)."""
        target = self.ess_threshold * self.n_particles
        base, buf = self._logw, np.empty_like(self._logw)

        def ess_at(t: float) -> float:
            # (Σ e)² / Σ e² with e = exp(lw − max): the ESS of the normalized weights, in a
            # few fused steps (the bisection calls it 17 times per tempered update)
            np.multiply(ll_new, t - current, out=buf)
            np.add(buf, base, out=buf)
            np.subtract(buf, buf.max(), out=buf)
            np.exp(buf, out=buf)
            total = float(buf.sum())
            return total * total / float(buf @ buf)

        if ess_at(1.0) >= target:
            return 1.0
        lo, hi = current, 1.0
        for _ in range(16):  # the interval shrinks to 1.5e-5 of its width: plenty
            mid = 0.5 * (lo + hi)
            if ess_at(mid) >= target:
                lo = mid
            else:
                hi = mid
        return max(lo, current + 1e-6 * (1.0 - current)) if lo > current else hi

    def _start_gradient(self, idx: np.ndarray, eff: np.ndarray) -> np.ndarray | None:
        """The log-likelihood's gradient in w at particles ``idx`` under weights ``eff``,
        from the kept one plus the factors whose weight changed (None: evaluate afresh)."""
        if self._grad is None or self._grad_eff.shape[0] > eff.shape[0]:
            return None
        delta = eff.copy()
        delta[: self._grad_eff.shape[0]] -= self._grad_eff
        changed = np.flatnonzero(delta)
        if changed.size == 0:
            return self._grad[idx]
        if changed.size > max(8, eff.shape[0] // 4):
            return None
        part = FactorTable(self.dim)
        part.extend([self._table.factors[i] for i in changed])
        _, g = part.log_probs_and_gradient(self._w[idx], delta[changed], beta=self.beta, fast=True)
        assert g is not None
        return self._grad[idx] + g

    def _resample_move(self, effective_weights: np.ndarray, *, waste_free: bool = True) -> None:
        own = self._own_weights()
        chol = proposal_factor(self._v, own)
        p = self.chain_length if waste_free else 1
        n_chains = -(-self.n_particles // p)
        idx = _systematic_resample(own, self._rng, n_chains)
        self._logw = np.zeros(self.n_particles)
        g0 = self._start_gradient(idx, effective_weights)
        v, w, lp, g, stats = gaussian_mala_moves(
            self._v[idx],
            self._table,
            effective_weights,
            beta=self.beta,
            chol=chol,
            step=self._scale,
            n_moves=p - 1 if p > 1 else self.n_moves,
            rng=self._rng,
            keep_path=p > 1,
            start=None if g0 is None else (self._w[idx], self._lp[idx], g0),
        )
        # waste-free: the chains' states, start included, are the new particles (the last
        # states of a few chains are dropped when N is not a multiple of the chain length)
        self._v, self._w, self._lp = (
            v[: self.n_particles],
            w[: self.n_particles],
            lp[: self.n_particles],
        )
        self._grad, self._grad_eff = g[: self.n_particles], effective_weights.copy()
        self.last_accept_rate = stats.accept_rate
        self._scale = float(
            np.clip(self._scale * np.exp(2.0 * (stats.accept_rate - MALA_TARGET_ACCEPT)), 1e-4, 4.0)
        )
        self.n_resamples += 1

    def rejuvenate(self, *, n_moves: int) -> None:
        """Resample and run ``n_moves`` extra Metropolis moves (e.g. in a background task);
        a :attr:`pending` update is settled first."""
        saved = self.n_moves
        self.n_moves = int(n_moves)
        try:
            with single_blas_thread():
                self._settle()
                self._resample_move(self._table.weights.copy(), waste_free=False)
        finally:
            self.n_moves = saved

    # ------------------------------------------------------------- copy & persistence
    def copy(self) -> LinearBayesReward:
        """An independent copy (its own generator state, particles and evidence)."""
        out = LinearBayesReward.from_dict(self.to_dict(), rng=np.random.default_rng())
        out._rng = np.random.default_rng(self._rng.bit_generator.random_raw())
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able state: hyper-parameters, particles, log-weights and evidence (a
        :attr:`pending` update is settled first)."""
        self.settle()
        return {
            "format": FORMAT,
            "dim": self.dim,
            "n_particles": self.n_particles,
            "beta": self.beta,
            "ess_threshold": self.ess_threshold,
            "n_moves": self.n_moves,
            "chain_length": self.chain_length,
            "scale": self._scale,
            "n_resamples": self.n_resamples,
            "particles": self._w.tolist(),
            "log_weights": self._logw.tolist(),
            "factors": [
                {"options": f.options.tolist(), "chosen": int(f.chosen), "weight": float(f.weight)}
                for f in self._table.factors
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, rng: np.random.Generator) -> LinearBayesReward:
        """Rebuild a posterior saved by :meth:`to_dict`.

        Raises:
            ValidationError: naming the field that is missing or malformed.
        """
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValidationError(f"linear reward: expected format {FORMAT!r}")
        try:
            out = cls(
                int(data["dim"]),
                n_particles=int(data["n_particles"]),
                rng=rng,
                beta=float(data["beta"]),
                ess_threshold=float(data["ess_threshold"]),
                n_moves=int(data["n_moves"]),
                chain_length=int(data.get("chain_length", 1)),
            )
            w = np.asarray(data["particles"], dtype=np.float64)
            logw = np.asarray(data["log_weights"], dtype=np.float64)
            factors = [
                ChoiceFactor(
                    np.asarray(f["options"], dtype=np.float64), int(f["chosen"]), float(f["weight"])
                )
                for f in data["factors"]
            ]
            scale = float(data["scale"])
            n_res = int(data.get("n_resamples", 0))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValidationError(f"linear reward: missing or malformed field ({exc})") from exc
        if w.shape != (out.n_particles, out.dim) or logw.shape != (out.n_particles,):
            raise ValidationError("linear reward: particles/log_weights have the wrong shape")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(logw))):
            raise ValidationError("linear reward: particles/log_weights must be finite")
        if np.any(np.linalg.norm(w, axis=1) >= 1.0):
            raise ValidationError("linear reward: particles must lie inside the unit ball")
        out._v = gaussian_from_ball(w)
        out._w = ball_from_gaussian(out._v)[0]
        out._logw = logw
        if factors:
            out._table.extend(factors)
            out._lp = out._table.factor_log_probs(w, beta=out.beta)
        out._scale = scale
        out.n_resamples = n_res
        return out
