"""``--protocol authors-code``: the published evaluation pipeline's choices, rebuilt.

Facts about the authors' evaluation code (interaction-lab/CLEA, ``evaluation_scripts`` and its
``irlpreference`` learner), as checked by an independent rebuild on the study's kinetic data
(docs/evaluation.md, "Two protocols"); this module is our own code for those choices:

- w_true = Φ(favorite) under each method's own features, and the favorite stays in the
  replayed training pairs (it wins every trial-9 pair);
- the linear learner: 10,000 fixed samples from the unit ball, Luce–Shepard choice with β = 1,
  no feature normalization (weights updated in log space here — the same numbers, no overflow);
- the "100 queries" are the 70 training pairs replayed once, in a random order: a 71-point
  curve; the reference repeats this for **100 random orderings** (its ``NUM_TRIALS``) and
  averages the curves — :data:`ORDERINGS`, spread over the seeds' splits here;
- alignment = cos(w_true, posterior mean), the value at q = 0 set to 0, and the curve (mean over
  the orderings) cut at its maximum before integrating: ``trapz(m[:argmax(m)+1], dx=.01)``;
- the reference kinetic encoder: a bidirectional 2-layer GRU with hidden size d/4 per direction,
  dropout .2 between layers, a random initial hidden state at every call (features included),
  and the 4 final hidden states (2 layers × 2 directions) concatenated as the d features
  (tanh-bounded; norm ≈ 2 at d = 8); its input is the joint trajectory in radians × 25
  (:data:`INPUT_SCALE`; the reference's loaders multiply ``behaviors.npy`` by 25). Our visual and
  auditory encoders are used as they are.

Completeness under this protocol fits the same neural reward on the 70 training pairs with the
favorite kept and reports held-out and training-pair accuracy like the default protocol.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from kuri_customizer.evaluation import metrics
from kuri_customizer.evaluation.protocol import EvalParticipant, RewardFitter
from kuri_customizer.evaluation.ranking import split_pairs
from kuri_customizer.learning.features.inputs import JOINT_MAX, JOINT_MIN
from kuri_customizer.names import Modality

if TYPE_CHECKING:
    from kuri_customizer.learning.features.encoders import FeatureNet

N_SAMPLES = 10_000
"""Fixed unit-ball samples of the linear learner."""
BETA = 1.0
"""Luce–Shepard rationality."""
DX = 0.01
"""Step of the trapezoid rule over queries."""
ORDERINGS = 100
"""Random orderings of the replayed training pairs per participant whose curves are averaged
before the cut (the reference: 100 per participant, one split); spread over the seeds' splits."""
INPUT_SCALE = 25.0
"""The reference kinetic encoder's input: joint angles in radians times this factor."""
PAPER_TABLE_I: dict[tuple[str, str], float] = {
    ("kinetic", "clea"): 0.284,
    ("kinetic", "random"): 0.003,
    ("visual", "clea+ae"): 0.315,
    ("auditory", "clea+vae"): 0.438,
}
"""The paper's AUC of alignment at d = 8 that can be set beside ours (Table I; the random
kinetic value as the issue quotes it)."""


class AuthorsGRUTrunk(nn.Module):
    """The reference kinetic encoder: (B, T, 3) → (B, d), random initial state at every call.

    Args:
        dim: feature size d (a multiple of 4).
        seed: seeds the generator of the initial states (so a run repeats; each call still
            draws new states, as the reference does).
        input_scale: our inputs (joints scaled to [−1, 1]) are mapped back to radians and
            multiplied by this (the reference's × 25); None feeds them as they are.
    """

    def __init__(self, dim: int, *, seed: int = 0, input_scale: float | None = INPUT_SCALE) -> None:
        super().__init__()
        if dim % 4:
            raise ValueError(f"authors-code kinetic encoder: d must be a multiple of 4, got {dim}")
        self.hidden = dim // 4
        self.gru = nn.GRU(
            input_size=3, hidden_size=self.hidden, num_layers=2, batch_first=True,
            bidirectional=True, dropout=0.2,
        )  # fmt: skip
        self.out_features = dim
        self._gen = torch.Generator().manual_seed(int(seed) + 11)
        self.input_scale = input_scale

        self._lo = torch.as_tensor(np.asarray(JOINT_MIN, dtype=np.float32))
        self._span = torch.as_tensor(np.asarray(JOINT_MAX, dtype=np.float32)) - self._lo

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.input_scale is not None:  # [−1, 1] → radians → × 25
            x = ((x + 1.0) * 0.5 * self._span + self._lo) * self.input_scale
        h0 = torch.randn(4, x.shape[0], self.hidden, generator=self._gen, dtype=x.dtype)
        _, h = self.gru(x, h0)  # (4, B, d/4)
        return h.permute(1, 0, 2).reshape(x.shape[0], -1)


def authors_net(modality: Modality, dim: int, method: str, *, seed: int) -> FeatureNet | None:
    """The network a learned method trains under this protocol (None = our default one).

    Kinetic: :class:`AuthorsGRUTrunk` as the encoder, its output the features (no MLP head); the
    decoder and VAE head of the reconstruction variants are ours, sized to d.
    """
    if modality is not Modality.KINETIC:
        return None
    from kuri_customizer.learning.features.encoders import make_net

    net = make_net(modality, dim, method, seed=seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        net.trunk = AuthorsGRUTrunk(dim, seed=seed)
        net.head = nn.Sequential()  # the GRU states are the features
        if net.logvar_head is not None:
            net.logvar_head = nn.Linear(dim, dim)
    return net


def unit_ball(n: int, dim: int, *, seed: int = 0) -> np.ndarray:
    """``n`` points uniform in the d-dimensional unit ball (seeded), shape (n, d)."""
    rng = np.random.default_rng([seed, dim, n])
    g = rng.standard_normal((n, dim))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    return g * rng.random((n, 1)) ** (1.0 / dim)


def alignment_curve(
    features: np.ndarray, pairs: np.ndarray, w_true: np.ndarray, samples: np.ndarray
) -> np.ndarray:
    """cos(w_true, posterior mean) after 0..P replayed pairs (index 0 set to 0): shape (P + 1,).

    Args:
        features: raw Φ of every row (not rescaled), shape (N, d).
        pairs: [loser, winner] rows in the order they are replayed, shape (P, 2).
        w_true: Φ(favorite), shape (d,).
        samples: the fixed samples of w, shape (S, d).
    """
    logw = np.zeros(len(samples))
    out = np.zeros(len(pairs) + 1)
    for q, (loser, winner) in enumerate(pairs, start=1):
        margin = BETA * samples @ (features[winner] - features[loser])
        logw -= np.logaddexp(0.0, -margin)  # log P(winner) under Luce–Shepard
        p = np.exp(logw - logw.max())
        out[q] = float(metrics.cosine(p @ samples / p.sum(), w_true))
    return out


def alignment_curves(
    features: np.ndarray, pairs: np.ndarray, w_true: np.ndarray, samples: np.ndarray,
    orders: Sequence[np.ndarray],
) -> np.ndarray:  # fmt: skip
    """:func:`alignment_curve` for several orderings of the same pairs: shape (K, P + 1).

    The per-pair log-likelihoods of every sample are computed once; each ordering is a
    cumulative sum of their rows (the same numbers as replaying the pairs one by one).
    """
    F = np.asarray(features, dtype=np.float64)
    P = np.asarray(pairs)
    margin = BETA * (samples @ (F[P[:, 1]] - F[P[:, 0]]).T).T  # (P, S)
    loglik = -np.logaddexp(0.0, -margin)
    wn = np.asarray(w_true, dtype=np.float64)
    wn = wn / max(float(np.linalg.norm(wn)), 1e-300)
    out = np.zeros((len(orders), len(P) + 1))
    for k, order in enumerate(orders):
        c = np.cumsum(loglik[np.asarray(order)], axis=0)
        c -= c.max(axis=1, keepdims=True)
        p = np.exp(c)
        mean = (p @ samples) / p.sum(axis=1, keepdims=True)
        norm = np.linalg.norm(mean, axis=1)
        out[k, 1:] = np.where(norm > 0, (mean @ wn) / np.maximum(norm, 1e-300), 0.0)
    return out


def cut_auc(curve: np.ndarray) -> float:
    """``trapz(m[:argmax(m)+1], dx=.01)`` (0 for a curve whose maximum is its first point)."""
    m = np.asarray(curve, dtype=np.float64)
    head = m[: int(np.argmax(m)) + 1]
    return float(np.sum((head[1:] + head[:-1]) / 2.0) * DX) if len(head) > 1 else 0.0


@dataclass(frozen=True)
class AuthorsScore:
    """One participant under the authors-code protocol (mean over seeds)."""

    pid: str
    auc: float
    """:func:`cut_auc` of the mean curve over the seeds' orderings."""
    final_alignment: float
    """The mean curve's last point (after every training pair)."""
    tpa_test: float
    tpa_train: float
    explainability: float
    explainability_centered: float
    curve: np.ndarray
    """Mean curve over the orderings, shape (71,) for 70 training pairs."""


def score_participant(
    features: np.ndarray,
    part: EvalParticipant,
    *,
    seeds: Sequence[int],
    fit: RewardFitter | None,
    samples: np.ndarray,
    orderings: int = ORDERINGS,
) -> AuthorsScore:
    """Score one participant: the same 70/30 split per seed as the default protocol.

    ``orderings`` random orders of each split's training pairs in all (``ceil(orderings /
    len(seeds))`` per seed); the AUC is :func:`cut_auc` of their mean curve.
    """
    F = np.asarray(features, dtype=np.float64)
    w_true = F[part.favorite]
    curves, test, train = [], [], []
    per_seed = max(1, -(-int(orderings) // max(1, len(seeds))))
    for seed in seeds:
        rng = np.random.default_rng([seed, zlib.crc32(part.pid.encode("utf-8"))])
        split = split_pairs(part.pairs, rng=rng)
        tr, te = part.pairs[split.train], part.pairs[split.test]
        if fit is not None:
            r = fit(F, tr, seed)
            test.append(metrics.preference_accuracy(r, te))
            train.append(metrics.preference_accuracy(r, tr))
        orders = [rng.permutation(len(tr)) for _ in range(per_seed)]
        curves.append(alignment_curves(F, tr, w_true, samples, orders))
    curve = np.concatenate(curves).mean(axis=0)
    ex = list(part.exemplars)
    centered = F - F.mean(axis=0, keepdims=True)
    nan = float("nan")
    return AuthorsScore(
        pid=part.pid,
        auc=cut_auc(curve),
        final_alignment=float(curve[-1]),
        tpa_test=float(np.mean(test)) if test else nan,
        tpa_train=float(np.mean(train)) if train else nan,
        explainability=metrics.nearest_exemplar_cosine(F[part.favorite], F[ex]) if ex else nan,
        explainability_centered=(
            metrics.nearest_exemplar_cosine(centered[part.favorite], centered[ex]) if ex else nan
        ),
        curve=curve,
    )
