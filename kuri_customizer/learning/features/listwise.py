"""A CLEA-family member that fits the study's data: listwise explored-vs-ignored, per signal.

    cfg = ListwiseConfig(modality=Modality.KINETIC, dim=16)
    out = train_listwise(cfg, x, refs, presented_sets)     # learning.study.ExplorationSet rows
    out.features[None]        # (N, d) item features;  out.features[Signal.IDLE] with signal_feature

CLEA's triplets ask that two items one person explored in a list be closer than an explored and
an ignored one; on held-out designers an untrained encoder already scores *below* chance on
those triplets (.41 kinetic), i.e. the items one person tries in a list are less alike than a
tried and a passed-over one. What the data do support is the choice itself: from a list shown
for a signal, the person tried these and not those. This objective models exactly that: a
learned unit vector q_s per signal, an item's score cos(Φ(x), q_s)/τ, and the InfoNCE loss of
each explored item against the ignored items of its own list
(:func:`kuri_customizer.learning.features.losses.listwise_nce_loss`).

Features: Φ(x) (the encoder's output), or with ``signal_feature`` per signal
[Φ̂ | w·Φ̂·q̂_s] — the signal's learned score appended as one more, weighted column, so the
app's similarity-to-the-population prior and its linear reward both see it.

Validation: 25 % of the people (seeded) held out; the per-list AUC of explored vs ignored
items under the signal score, after every epoch; the best epoch is kept (early stopping).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.names import BehaviorRef, Modality, Signal

SIGNALS = list(Signal)


@dataclass(frozen=True)
class ListwiseConfig:
    """Settings of one listwise run."""

    modality: Modality
    dim: int = 16
    epochs: int = 100
    """Max epochs (one pass over the training lists each)."""
    patience: int = 30
    """Stop after this many epochs without a better validation AUC (0 = never)."""
    seed: int = 0
    lr: float = 1e-3
    tau: float = 0.1
    """Softmax temperature of the cosine scores."""
    negatives: int = 32
    """Ignored items drawn (with replacement) per explored item."""
    batch_lists: int = 32
    val_fraction: float = 0.25
    signal_feature: bool = False
    """Append the signal's score as a feature column (per-signal features)."""
    signal_weight: float = 2.0
    """Weight of that column next to the unit-norm Φ̂."""

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["modality"] = self.modality.value
        return d


@dataclass
class ListwiseResult:
    """A trained listwise model's outputs."""

    features: dict[Signal | None, np.ndarray]
    """None → Φ (N, d); with ``signal_feature`` also one (N, d + 1) matrix per signal."""
    queries: np.ndarray
    """The learned unit signal vectors, shape (4, d), rows in ``Signal`` order."""
    info: dict[str, Any] = field(default_factory=dict)
    state: dict[str, Any] = field(default_factory=dict)
    """The encoder's weights and the signal vectors (``init`` of a fine-tune)."""


@dataclass(frozen=True)
class _List:
    explored: np.ndarray
    ignored: np.ndarray
    signal: int
    user: str


def _lists(sets: Sequence[Any], refs: Sequence[BehaviorRef]) -> list[_List]:
    row = {r: i for i, r in enumerate(refs)}
    out = []
    for s in sets:
        ex = sorted({row[r] for r in s.explored if r in row})
        ig = sorted({row[r] for r in s.ignored if r in row} - set(ex))
        if ex and ig:
            out.append(_List(np.array(ex), np.array(ig), SIGNALS.index(s.signal), s.user))
    return out


def _auc(scores: np.ndarray, lists: Sequence[_List]) -> float:
    vals = []
    for ls in lists:
        s = scores[ls.signal]
        e, i = s[ls.explored][:, None], s[ls.ignored][None, :]
        vals.append(float(np.mean((e > i) + 0.5 * (e == i))))
    return float(np.mean(vals)) if vals else float("nan")


def train_listwise(
    config: ListwiseConfig,
    x: np.ndarray,
    refs: Sequence[BehaviorRef],
    sets: Sequence[Any],
    *,
    init: ListwiseResult | None = None,
) -> ListwiseResult:
    """Train the encoder and the signal vectors on ``sets``; embed every row of ``x``.

    ``init`` starts from an earlier result's weights (a personal fine-tune of a population
    model); a single person's lists are then split by order (the last 25 % validate) — with
    fewer than 4 lists there is no validation and every epoch is kept (the last one wins).
    """
    import torch

    from kuri_customizer.learning.features.encoders import make_net
    from kuri_customizer.learning.features.losses import listwise_nce_loss

    lists = _lists(sets, refs)
    if not lists:
        raise KuriError(
            f"listwise {config.modality.value}: no list with a tried and an ignored item"
        )
    users = sorted({ls.user for ls in lists})
    rng = np.random.default_rng(config.seed)
    n_val = int(round(config.val_fraction * len(users))) if len(users) > 1 else 0
    held = set(rng.permutation(users)[:n_val].tolist())
    train = [ls for ls in lists if ls.user not in held]
    val = [ls for ls in lists if ls.user in held]
    if len(users) == 1 and len(lists) >= 4 and config.val_fraction > 0:
        cut = len(lists) - max(1, int(round(config.val_fraction * len(lists))))
        train, val = lists[:cut], lists[cut:]
    xt = torch.as_tensor(np.asarray(x, dtype=np.float32))
    net = make_net(config.modality, config.dim, "random", seed=config.seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed + 1)
        q = torch.nn.Parameter(torch.randn(len(SIGNALS), config.dim))
    if init is not None:
        net.load_state_dict(init.state["net"])
        with torch.no_grad():
            q.copy_(torch.as_tensor(init.state["q"]))
    opt = torch.optim.Adam([*net.parameters(), q], lr=config.lr)
    val_rows = (
        np.unique(np.concatenate([np.r_[v.explored, v.ignored] for v in val])) if val else None
    )

    def val_auc() -> float:
        if val_rows is None:
            return float("nan")
        z = np.zeros((len(x), config.dim), dtype=np.float32)
        z[val_rows] = net.embed(xt[torch.as_tensor(val_rows)]).numpy()
        zn = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
        qn = q.detach().numpy()
        qn = qn / np.linalg.norm(qn, axis=1, keepdims=True)
        return _auc(qn @ zn.T, val)

    c0, t0 = time.process_time(), time.perf_counter()
    best = val_auc()
    initial = best
    best_state = ({k: v.clone() for k, v in net.state_dict().items()}, q.detach().clone())
    best_epoch, since, steps = 0, 0, 0
    history = [{"epoch": 0, "val_auc": best}]
    for epoch in range(1, config.epochs + 1):
        order = rng.permutation(len(train))
        losses = []
        for b in range(0, len(order), config.batch_lists):
            batch = [train[int(i)] for i in order[b : b + config.batch_lists]]
            cand = np.stack([
                np.r_[rng.choice(ls.explored), rng.choice(ls.ignored, size=config.negatives)]
                for ls in batch
            ])  # fmt: skip
            uniq, inv = np.unique(cand, return_inverse=True)
            z = net(xt[torch.as_tensor(uniq)])[0]
            z = torch.nn.functional.normalize(z, dim=1)[torch.as_tensor(inv.reshape(cand.shape))]
            qs = torch.nn.functional.normalize(q, dim=1)[
                torch.as_tensor([ls.signal for ls in batch])
            ]
            scores = (z * qs[:, None, :]).sum(-1) / config.tau
            loss = listwise_nce_loss(scores).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            steps += 1
            losses.append(float(loss.detach()))
        acc = val_auc()
        history.append({"epoch": epoch, "loss": float(np.mean(losses)), "val_auc": acc})
        if val_rows is None or acc > best:
            best, best_epoch, since = acc, epoch, 0
            best_state = ({k: v.clone() for k, v in net.state_dict().items()}, q.detach().clone())
        else:
            since += 1
            if config.patience and since >= config.patience:
                break
    net.load_state_dict(best_state[0])
    qv = torch.nn.functional.normalize(best_state[1], dim=1).numpy()
    with torch.no_grad():
        phi = net.embed(xt).numpy().astype(np.float64)
    feats: dict[Signal | None, np.ndarray] = {None: phi}
    if config.signal_feature:
        unit = phi / np.maximum(np.linalg.norm(phi, axis=1, keepdims=True), 1e-12)
        for k, sig in enumerate(SIGNALS):
            col = unit @ qv[k]
            feats[sig] = np.hstack([unit, config.signal_weight * col[:, None]])
    info = {
        "method": "nce-sig" if config.signal_feature else "nce",
        "epochs_run": len(history) - 1,
        "best_epoch": best_epoch,
        "val_auc": best,
        "initial_val_auc": initial,
        "steps": steps,
        "n_train_lists": len(train),
        "n_val_lists": len(val),
        "held_out": sorted(held),
        "train_seconds": round(time.perf_counter() - t0, 2),
        "train_cpu_seconds": round(time.process_time() - c0, 2),
        "history": history,
        "config": config.to_json(),
    }
    state = {"net": {k: v.clone() for k, v in net.state_dict().items()}, "q": best_state[1].numpy()}
    return ListwiseResult(feats, qv, info, state)
