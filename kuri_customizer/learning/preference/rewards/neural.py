"""Neural Bradley–Terry reward: an ensemble of MLPs d → 256 → 256 → 1 over CLEA features.

Training follows the CLEA paper: softmax cross-entropy over each answer's options (for a pair
this is the Bradley–Terry loss), plus an L2 penalty with weight .01 on the predicted rewards
(the paper; the authors' code uses L1), 60 epochs of Adam, batch 16. A "none of these" option
gets the reward minus the mean of the shown options' predicted rewards, as in the study.

Uncertainty comes from a small deep ensemble (Lakshminarayanan et al. 2017): ``n_members``
networks, each with its own seed and its own bootstrap resample of the answers; the spread
of their predictions is the reported uncertainty. Torch is imported inside the functions.
"""

from __future__ import annotations

import io
import pickle
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.preference.rewards.evidence import (
    ChoiceEvidence,
    Evidence,
    ExplorationEvidence,
    PreferenceEvidence,
    RankingEvidence,
)
from kuri_customizer.paths import atomic_write_bytes

FORMAT = "kuri-neural-reward/1"


@dataclass(frozen=True)
class _Group:
    options: np.ndarray  # (k, d) real options only
    chosen: int  # index, or k for the none-option
    none_option: bool
    weight: float


def _groups_of(evidence: Iterable[Evidence], dim: int) -> list[_Group]:
    out: list[_Group] = []
    for ev in evidence:
        if isinstance(ev, ChoiceEvidence):
            f = ev.factors()[0]
            k = f.options.shape[0] - (1 if ev.none_option else 0)
            out.append(_Group(f.options[:k], f.chosen, ev.none_option, f.weight))
        elif isinstance(ev, (PreferenceEvidence, RankingEvidence, ExplorationEvidence)):
            for f in ev.factors():
                out.append(_Group(f.options, f.chosen, False, f.weight))
        else:
            raise ValidationError(f"evidence: unsupported type {type(ev).__name__}")
    for g in out:
        if g.options.shape[1] != dim:
            raise ValidationError(f"evidence: expected dimension {dim}, got {g.options.shape[1]}")
    return out


class NeuralReward:
    """An ensemble of Bradley–Terry MLP rewards.

    Args:
        dim: feature dimension d.
        seed: seeds every member's initialization, bootstrap and batching.
        n_members: ensemble size (uncertainty = std of the members' predictions).
        hidden: hidden width (256 in the paper).
        epochs: training epochs (60).
        batch_size: answers per batch (16).
        lr: Adam learning rate.
        l2: weight of the mean squared predicted reward (.01).
        bootstrap: train each member on a bootstrap resample of the answers.
    """

    def __init__(
        self,
        dim: int,
        *,
        seed: int,
        n_members: int = 5,
        hidden: int = 256,
        epochs: int = 60,
        batch_size: int = 16,
        lr: float = 1e-3,
        l2: float = 0.01,
        bootstrap: bool = True,
    ) -> None:
        if dim < 1 or n_members < 1 or hidden < 1 or epochs < 0 or batch_size < 1:
            raise ValidationError("neural reward: dim, n_members, hidden, batch_size must be ≥ 1")
        self.dim = int(dim)
        self.seed = int(seed)
        self.n_members = int(n_members)
        self.hidden = int(hidden)
        self.epochs = int(epochs)
        self.batch_size = int(batch_size)
        self.lr = float(lr)
        self.l2 = float(l2)
        self.bootstrap = bool(bootstrap)
        self._evidence: list[Evidence] = []
        self._members = [self._new_member(i) for i in range(self.n_members)]
        self.last_loss = float("nan")
        """Mean training loss of the last epoch (over members)."""

    def _new_member(self, i: int) -> Any:
        import torch

        gen = torch.Generator().manual_seed(self.seed * 1000 + i)
        net = torch.nn.Sequential(
            torch.nn.Linear(self.dim, self.hidden),
            torch.nn.ReLU(),
            torch.nn.Linear(self.hidden, self.hidden),
            torch.nn.ReLU(),
            torch.nn.Linear(self.hidden, 1),
        ).double()
        with torch.no_grad():
            for p in net.parameters():
                if p.ndim == 2:
                    bound = 1.0 / np.sqrt(p.shape[1])
                    p.uniform_(-bound, bound, generator=gen)
                else:
                    p.zero_()
        return net

    @property
    def n_answers(self) -> int:
        """How many pieces of evidence the model was fitted on."""
        return len(self._evidence)

    def update(self, evidence: Evidence | Iterable[Evidence]) -> None:
        """Add evidence and retrain every member from scratch (seconds, not milliseconds)."""
        items = (
            [evidence]
            if isinstance(
                evidence, (PreferenceEvidence, ChoiceEvidence, RankingEvidence, ExplorationEvidence)
            )
            else list(evidence)
        )
        self.fit(self._evidence + items)

    def fit(self, evidence: Iterable[Evidence]) -> NeuralReward:
        """Train every member on ``evidence`` (replacing earlier training)."""
        import torch

        items = list(evidence)
        groups = _groups_of(items, self.dim)
        self._evidence = items
        self._members = [self._new_member(i) for i in range(self.n_members)]
        if not groups or self.epochs == 0:
            return self
        kmax = max(g.options.shape[0] for g in groups)
        x = np.zeros((len(groups), kmax, self.dim))
        mask = np.zeros((len(groups), kmax), dtype=bool)
        for j, g in enumerate(groups):
            x[j, : g.options.shape[0]] = g.options
            mask[j, : g.options.shape[0]] = True
        xt = torch.from_numpy(x)
        mt = torch.from_numpy(mask)
        chosen = torch.tensor([g.chosen for g in groups])
        has_none = torch.tensor([g.none_option for g in groups])
        wt = torch.tensor([g.weight for g in groups], dtype=torch.float64)
        losses = []
        for i, net in enumerate(self._members):
            rng = np.random.default_rng(self.seed * 1000 + i)
            pool = (
                rng.integers(0, len(groups), len(groups))
                if self.bootstrap and len(groups) > 1
                else np.arange(len(groups))
            )
            opt = torch.optim.Adam(net.parameters(), lr=self.lr)
            epoch_loss = 0.0
            for _ in range(self.epochs):
                order = rng.permutation(pool)
                total, count = 0.0, 0
                for b in range(0, len(order), self.batch_size):
                    idx = torch.from_numpy(order[b : b + self.batch_size])
                    loss = self._loss(net, xt[idx], mt[idx], chosen[idx], has_none[idx], wt[idx])
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
                    total += loss.item() * len(idx)
                    count += len(idx)
                epoch_loss = total / max(count, 1)
            losses.append(epoch_loss)
        self.last_loss = float(np.mean(losses))
        return self

    def _loss(self, net: Any, x: Any, mask: Any, chosen: Any, has_none: Any, weight: Any) -> Any:
        import torch

        b, k, _ = x.shape
        r = net(x.reshape(b * k, -1)).reshape(b, k)
        r_masked = r.masked_fill(~mask, 0.0)
        mean_r = r_masked.sum(1) / mask.sum(1)
        none_r = torch.where(has_none, -mean_r, torch.full_like(mean_r, -torch.inf))
        logits = torch.cat([r.masked_fill(~mask, -torch.inf), none_r[:, None]], dim=1)
        # the none-option sits at column k; a chosen index == options count means "none"
        n_real = mask.sum(1)
        target = torch.where(chosen >= n_real, torch.full_like(chosen, k), chosen)
        ce = torch.nn.functional.cross_entropy(logits, target, reduction="none")
        reg = (r_masked**2).sum(1) / mask.sum(1)
        return ((ce + self.l2 * reg) * weight).sum() / weight.sum().clamp_min(1e-12)

    # ---------------------------------------------------------------------- scoring
    def reward_samples(self, features: np.ndarray) -> np.ndarray:
        """Each member's predicted reward per row, shape (n_members, N)."""
        import torch

        f = np.asarray(features, dtype=np.float64)
        if f.ndim != 2 or f.shape[1] != self.dim:
            raise ValidationError(f"features: expected shape (N, {self.dim}), got {f.shape}")
        with torch.no_grad():
            ft = torch.from_numpy(np.ascontiguousarray(f))
            return np.stack([net(ft).reshape(-1).numpy() for net in self._members])

    def expected_reward(self, features: np.ndarray) -> np.ndarray:
        """Ensemble-mean reward per row of ``features`` (N, d) → (N,)."""
        return self.reward_samples(features).mean(axis=0)

    def uncertainty(self, features: np.ndarray) -> np.ndarray:
        """Ensemble standard deviation per row (N, d) → (N,)."""
        return self.reward_samples(features).std(axis=0)

    # ------------------------------------------------------------------- persistence
    def save(self, path: Path) -> None:
        """Write hyper-parameters and weights atomically (torch format)."""
        import torch

        buf = io.BytesIO()
        torch.save(
            {
                "format": FORMAT,
                "config": self._config(),
                "members": [n.state_dict() for n in self._members],
            },
            buf,
        )
        atomic_write_bytes(Path(path), buf.getvalue())

    def _config(self) -> dict[str, Any]:
        return {
            "dim": self.dim,
            "seed": self.seed,
            "n_members": self.n_members,
            "hidden": self.hidden,
            "epochs": self.epochs,
            "batch_size": self.batch_size,
            "lr": self.lr,
            "l2": self.l2,
            "bootstrap": self.bootstrap,
        }

    @classmethod
    def load(cls, path: Path) -> NeuralReward:
        """Read a model written by :meth:`save`.

        Raises:
            ValidationError: naming the file when it is not such a model.
        """
        import torch

        try:
            data = torch.load(Path(path), map_location="cpu", weights_only=True)
            if data.get("format") != FORMAT:
                raise KeyError("format")
            cfg = data["config"]
            out = cls(int(cfg.pop("dim")), **cfg)
            for net, sd in zip(out._members, data["members"], strict=True):
                net.load_state_dict(sd)
        except (
            OSError,
            KeyError,
            TypeError,
            ValueError,
            RuntimeError,
            pickle.UnpicklingError,
        ) as exc:
            raise ValidationError(f"{path}: not a neural reward model ({exc})") from exc
        return out
