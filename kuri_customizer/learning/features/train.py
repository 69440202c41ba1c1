"""Training of feature networks: the six methods, one process or DDP over ``nproc`` processes.

One code path: :func:`fit` runs in a single process (``world = 1``) or in each of ``nproc``
processes started by :func:`train` (gloo backend, CPU). Every process draws the same *global*
batch from the same seeded generators and computes its slice; each local loss is divided by the
global batch size and multiplied by the world size, so DDP's gradient average equals the
single-process gradient of the global batch, and the parameters match within float error.

Epochs: for triplet methods one pass over the (de-duplicated) training sets, drawing
``triplets_per_set`` triplets from each set (so every set weighs the same whatever its size);
for ``ae`` / ``vae`` one pass over the library's items. Batches are always full: the last one
wraps around into a fresh permutation.

Budgets are counted in work, never in time, so the same config and seeds give the same network
on a quiet and on a busy machine (at a fixed torch thread count): ``epochs`` and, optionally,
``max_steps`` (optimizer steps in all). ``max_seconds`` is an optional extra cap, measured in this
process's CPU time by default (``clock``); a capped run depends on the machine's speed.

Validation: triplet accuracy of a fixed seeded sample of triplets from the held-out sets
(epoch 0 = before training; then every ``val_every`` epochs and after the last one).
``selection`` decides which weights are kept: ``last`` (the default: the state after the whole
budget) or ``val`` (triplet methods: the epoch of best validation accuracy, validated every epoch,
stopping after ``patience`` epochs without improvement). Validation triplet accuracy of an
untrained encoder can be below chance (docs/evaluation.md), so ``val`` can keep epoch 0 — the
untrained network; :attr:`TrainResult.selected_untrained` says so.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.features.encoders import (
    BETAS,
    MARGINS,
    FeatureNet,
    check_dim,
    make_net,
    method_spec,
)
from kuri_customizer.learning.features.losses import kl_loss, recon_loss, symmetric_triplet_loss
from kuri_customizer.learning.features.triplets import (
    IndexedSet,
    sample_triplets,
    triplet_accuracy,
    validation_triplets,
)
from kuri_customizer.names import Modality, Signal

ProgressFn = Callable[[int, int, dict], None]
"""``progress(epoch, epochs, metrics)`` after each epoch (rank 0 only)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides a training run (recorded in the model file)."""

    modality: Modality
    """Which modality's encoder."""
    method: str = "clea"
    """``random``, ``ae``, ``vae``, ``clea``, ``clea+ae`` or ``clea+vae``."""
    dim: int = 16
    """Feature size d."""
    signal: Signal | None = None
    """Train on this signal's sets only; None = one model for all signals."""
    epochs: int = 100
    """Maximum epochs."""
    max_steps: int | None = None
    """Stop after this many optimizer steps in all (None = ``epochs`` decides)."""
    selection: str = "last"
    """Which weights are kept: ``last`` (after the whole budget) or ``val`` (triplet methods:
    best validation triplet accuracy, with early stopping after ``patience`` epochs)."""
    val_every: int = 1
    """With ``selection="last"``: validate every this many epochs (and after the last)."""
    batch_size: int = 128
    """Global batch (triplets, or items for ae/vae), split over processes."""
    lr: float = 1e-3
    """Adam learning rate."""
    margin: float | None = None
    """Triplet margin α; None = the paper's (visual .1, auditory .1, kinetic 2)."""
    beta: float | None = None
    """KL weight β; None = the paper's (visual 1, auditory 10, kinetic 10)."""
    recon_weight: float = 1.0
    """Weight of the reconstruction loss next to the triplet loss."""
    triplets_per_set: int = 1
    """Triplets drawn from each training set per epoch."""
    patience: int = 30
    """With ``selection="val"``: epochs without a better validation accuracy before stopping
    (0 = never stop)."""
    val_triplets_per_set: int = 20
    """Fixed validation triplets per held-out set."""
    seed: int = 0
    """Seeds the initial weights, the triplet draws and the VAE noise."""
    max_seconds: float | None = None
    """Optional cap on training time (None = no limit, the default: budgets are epochs/steps)."""
    clock: str = "cpu"
    """What ``max_seconds`` and the history's ``seconds`` measure: this process's ``cpu`` time
    (the default; nearly independent of other load on the machine) or ``wall`` time."""
    nproc: int = 1
    """Processes for DDP (gloo, CPU); 1 = this process."""

    def __post_init__(self) -> None:
        method_spec(self.method)
        check_dim(self.dim)
        if self.epochs < 0 or self.batch_size < 1 or self.nproc < 1 or self.triplets_per_set < 1:
            raise ValidationError(
                "train: epochs ≥ 0, batch_size ≥ 1, nproc ≥ 1, triplets_per_set ≥ 1"
            )
        if self.max_steps is not None and self.max_steps < 0:
            raise ValidationError(f"train: max_steps must be ≥ 0, got {self.max_steps}")
        if self.selection not in ("last", "val"):
            raise ValidationError(f"train: selection must be last or val, got {self.selection!r}")
        if self.val_every < 1:
            raise ValidationError(f"train: val_every must be ≥ 1, got {self.val_every}")
        if self.clock not in ("wall", "cpu"):
            raise ValidationError(f"train: clock must be wall or cpu, got {self.clock!r}")
        if self.lr <= 0:
            raise ValidationError(f"train: lr must be > 0, got {self.lr}")

    @property
    def alpha(self) -> float:
        """The margin in use."""
        return MARGINS[self.modality] if self.margin is None else float(self.margin)

    @property
    def kl_beta(self) -> float:
        """The β in use."""
        return BETAS[self.modality] if self.beta is None else float(self.beta)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (enums as their values)."""
        d = asdict(self)
        d["modality"] = self.modality.value
        d["signal"] = self.signal.value if self.signal else None
        d["margin"], d["beta"] = self.alpha, self.kl_beta
        return d


@dataclass
class TrainResult:
    """The outcome of a run."""

    net: FeatureNet
    """The trained network (best validation epoch for triplet methods)."""
    history: list[dict] = field(default_factory=list)
    """Per epoch: ``epoch``, ``loss`` (mean training loss), ``val_acc``, ``seconds``."""
    best_epoch: int = 0
    """Epoch whose weights were kept."""
    val_acc: float = float("nan")
    """Validation triplet accuracy of the kept weights (NaN without validation sets)."""
    initial_val_acc: float = float("nan")
    """Validation triplet accuracy before training."""
    seconds: float = 0.0
    """Time of the training loop on ``config.clock``."""
    steps: int = 0
    """Optimizer steps taken."""
    cpu_seconds: float = 0.0
    """This process's CPU time in the training loop."""
    wall_seconds: float = 0.0
    """Wall time of the training loop."""
    method: str = ""
    """The method trained."""

    @property
    def selected_untrained(self) -> bool:
        """The kept weights are the initial ones although the method trains (epoch 0 kept)."""
        return self.method not in ("", "random") and self.best_epoch == 0


def _epoch_order(n: int, per: int, batch: int, rng: np.random.Generator) -> np.ndarray:
    """Indices 0..n-1, each ``per`` times, shuffled, wrapped to full batches: (steps, batch)."""
    base = np.concatenate([rng.permutation(n) for _ in range(per)])
    steps = max(1, math.ceil(len(base) / batch))
    while len(base) < steps * batch:
        base = np.concatenate([base, rng.permutation(n)])
    return base[: steps * batch].reshape(steps, batch)


def _effective_batch(config: TrainConfig, n_units: int, world: int) -> int:
    b = max(1, min(config.batch_size, n_units))
    return int(math.ceil(b / world) * world)


def _embed_rows(net: FeatureNet, x: torch.Tensor, rows: np.ndarray) -> np.ndarray:
    feats = np.zeros((len(x), net.dim), dtype=np.float32)
    if len(rows):
        feats[rows] = net.embed(x[torch.as_tensor(rows)]).numpy()
    return feats


def fit(
    config: TrainConfig,
    x: torch.Tensor,
    train_sets: Sequence[IndexedSet],
    val_sets: Sequence[IndexedSet],
    *,
    init_state: dict[str, torch.Tensor] | None = None,
    progress: ProgressFn | None = None,
    rank: int = 0,
    world: int = 1,
    net: FeatureNet | None = None,
) -> TrainResult:
    """Train in this process (one of ``world`` DDP processes when ``world > 1``).

    Args:
        config: the run's settings.
        x: encoder inputs of every item, shape (N, *input shape), float32.
        train_sets: training sets as item indices (unsampleable sets are ignored).
        val_sets: held-out sets for validation (may be empty).
        init_state: weights to start from (fine-tuning); entries whose name and shape match
            the new network are loaded, the rest keep their seeded initialization.
        net: train this network instead of ``make_net(config...)`` (another architecture with
            the same interface, e.g. the evaluation's rebuild of the reference encoder).
        progress: per-epoch callback (rank 0).
        rank: this process's rank.
        world: number of processes (a process group must already be initialized if > 1).
    """
    spec = method_spec(config.method)
    if net is None:
        net = make_net(config.modality, config.dim, config.method, seed=config.seed)
    if init_state:
        own = net.state_dict()
        own.update({k: v for k, v in init_state.items() if k in own and own[k].shape == v.shape})
        net.load_state_dict(own)
    model: torch.nn.Module = net
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        model = DistributedDataParallel(net)
    sets = [s for s in train_sets if s.can_sample]
    vtrip = validation_triplets(val_sets, per_set=config.val_triplets_per_set, seed=config.seed + 7)
    vrows = np.unique(vtrip) if len(vtrip) else np.zeros(0, dtype=np.int64)

    def validate() -> float:
        return triplet_accuracy(_embed_rows(net, x, vrows), vtrip) if len(vtrip) else float("nan")

    result = TrainResult(net=net, method=config.method)
    result.initial_val_acc = result.val_acc = validate()
    result.history.append(
        {"epoch": 0, "loss": float("nan"), "val_acc": result.val_acc, "seconds": 0.0}
    )
    if progress is not None and rank == 0:
        progress(0, config.epochs, result.history[-1])
    triplet_mode = spec.triplet
    n_units = len(sets) if triplet_mode else len(x)
    if config.method == "random" or config.epochs == 0 or n_units == 0 or config.max_steps == 0:
        return result
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    rng = np.random.default_rng(config.seed + 1)
    noise = torch.Generator().manual_seed(config.seed + 2)
    batch = _effective_batch(config, n_units, world)
    per = config.triplets_per_set if triplet_mode else 1
    local = batch // world
    lo, hi = rank * local, (rank + 1) * local
    select_val = config.selection == "val" and triplet_mode
    best_state = {k: v.clone() for k, v in net.state_dict().items()} if select_val else None
    best, best_epoch, stale = result.val_acc, 0, 0
    now = time.perf_counter if config.clock == "wall" else time.process_time
    start, cpu0, wall0 = now(), time.process_time(), time.perf_counter()
    stop = False
    for epoch in range(1, config.epochs + 1):
        order = _epoch_order(n_units, per, batch, rng)
        total, count = 0.0, 0
        net.train()
        for step_units in order:
            trip = sample_triplets(sets, step_units, rng) if triplet_mode else None
            eps = None
            if spec.vae:
                eps_all = torch.randn(
                    (batch, 3 if triplet_mode else 1, config.dim), generator=noise
                )
                eps = eps_all[lo:hi].reshape(-1, config.dim)
            rows = trip[lo:hi].reshape(-1) if trip is not None else step_units[lo:hi]
            xb = x[torch.as_tensor(rows)]
            mu, logvar, rec = model(xb, decode=spec.recon, eps=eps)
            per_item = torch.zeros(local)
            if triplet_mode:
                m = mu.view(local, 3, -1)
                per_item = per_item + symmetric_triplet_loss(
                    m[:, 0], m[:, 1], m[:, 2], margin=config.alpha
                )
            if rec is not None:
                r = config.recon_weight * recon_loss(rec, xb)
                per_item = per_item + (r.view(local, 3).sum(1) if triplet_mode else r)
            if logvar is not None:
                k = config.kl_beta * kl_loss(mu, logvar)
                per_item = per_item + (k.view(local, 3).sum(1) if triplet_mode else k)
            loss = per_item.sum() * (world / batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            result.steps += 1
            total += float(per_item.detach().sum())
            count += local
            if config.max_steps is not None and result.steps >= config.max_steps:
                stop = True
                break
            if config.max_seconds is not None:
                stop = _agree(now() - start >= config.max_seconds, world)
                if stop:
                    break
        total, count = _sum_all(total, count, world)
        last = stop or epoch == config.epochs
        acc = validate() if select_val or last or epoch % config.val_every == 0 else float("nan")
        elapsed = now() - start
        result.history.append(
            {"epoch": epoch, "loss": total / max(count, 1), "val_acc": acc, "seconds": elapsed}
        )
        if progress is not None and rank == 0:
            progress(epoch, config.epochs, result.history[-1])
        if not select_val:
            best, best_epoch = acc, epoch
        elif math.isnan(acc):
            best_epoch, best_state, best = epoch, None, acc
        elif acc > best or math.isnan(best):
            best, best_epoch, stale = acc, epoch, 0
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
        else:
            stale += 1
        if stop or (select_val and config.patience and stale >= config.patience):
            break
    if best_state is not None:
        net.load_state_dict(best_state)
    result.best_epoch, result.val_acc = best_epoch, best
    result.seconds = now() - start
    result.cpu_seconds = time.process_time() - cpu0
    result.wall_seconds = time.perf_counter() - wall0
    net.eval()
    return result


def _sum_all(total: float, count: int, world: int) -> tuple[float, int]:
    """(loss sum, item count) over every process."""
    if world == 1:
        return total, count
    import torch.distributed as dist

    t = torch.tensor([total, float(count)], dtype=torch.float64)
    dist.all_reduce(t)
    return float(t[0]), int(t[1])


def _agree(flag: bool, world: int) -> bool:
    """Rank 0's decision, shared with every process."""
    if world == 1:
        return flag
    import torch.distributed as dist

    t = torch.tensor([1 if flag else 0])
    dist.broadcast(t, src=0)
    return bool(t.item())


def train(
    config: TrainConfig,
    x: np.ndarray | torch.Tensor,
    train_sets: Sequence[IndexedSet],
    val_sets: Sequence[IndexedSet] = (),
    *,
    init_state: dict[str, torch.Tensor] | None = None,
    progress: ProgressFn | None = None,
    net: FeatureNet | None = None,
) -> TrainResult:
    """Train a feature network; ``config.nproc > 1`` runs DDP in that many processes.

    Args:
        config: the run's settings.
        x: encoder inputs of every item, shape (N, *input shape) (float16 or float32).
        train_sets: training sets as indices into ``x``.
        val_sets: held-out sets (validation + early stopping).
        init_state: weights to fine-tune from.
        progress: per-epoch callback.
        net: a network to train instead of the config's (one process only).

    Returns:
        The result; with DDP the network and history come from rank 0.
    """
    xt = (
        torch.as_tensor(np.asarray(x, dtype=np.float32))
        if not isinstance(x, torch.Tensor)
        else x.float()
    )
    if config.nproc == 1:
        return fit(
            config, xt, train_sets, val_sets, init_state=init_state, progress=progress, net=net
        )
    if net is not None:
        raise ValidationError("train: a given network trains in one process only (nproc = 1)")
    return _train_ddp(config, xt, train_sets, val_sets, init_state=init_state, progress=progress)


def _train_ddp(
    config: TrainConfig,
    x: torch.Tensor,
    train_sets: Sequence[IndexedSet],
    val_sets: Sequence[IndexedSet],
    *,
    init_state: dict[str, torch.Tensor] | None,
    progress: ProgressFn | None,
) -> TrainResult:
    import torch.multiprocessing as mp

    with tempfile.TemporaryDirectory(prefix="kuri-ddp-") as tmp:
        tmpdir = Path(tmp)
        payload = tmpdir / "payload.pt"
        torch.save(
            {
                "config": config,
                "x": x,
                "train": list(train_sets),
                "val": list(val_sets),
                "init": init_state,
            },
            payload,
        )
        ctx = mp.start_processes(
            _ddp_entry,
            args=(config.nproc, str(tmpdir)),
            nprocs=config.nproc,
            join=False,
            start_method="spawn",
        )
        out_path = tmpdir / "result.pt"
        progress_path = tmpdir / "progress.pt"
        seen = 0
        while not ctx.join(timeout=0.2):
            seen = _relay_progress(progress_path, seen, config, progress)
        _relay_progress(progress_path, seen, config, progress)
        out = torch.load(out_path, weights_only=False)
    net = make_net(config.modality, config.dim, config.method, seed=config.seed)
    net.load_state_dict(out["state"])
    net.eval()
    return TrainResult(net=net, **out["fields"])


def _relay_progress(path: Path, seen: int, config: TrainConfig, progress: ProgressFn | None) -> int:
    if progress is None or not path.is_file():
        return seen
    try:
        hist = torch.load(path, weights_only=False)
    except (OSError, RuntimeError, EOFError):
        return seen  # being replaced right now; read it next time
    for h in hist[seen:]:
        progress(int(h["epoch"]), config.epochs, h)
    return len(hist)


def _ddp_entry(rank: int, world: int, tmp: str) -> None:
    """One DDP process: join the group, run :func:`fit`, rank 0 writes the result."""
    import torch.distributed as dist

    torch.set_num_threads(max(1, (os.cpu_count() or 1) // world))
    tmpdir = Path(tmp)
    data = torch.load(tmpdir / "payload.pt", weights_only=False)
    init = f"file://{tmpdir / 'rendezvous'}"
    dist.init_process_group("gloo", init_method=init, rank=rank, world_size=world)
    history: list[dict] = []

    def progress(epoch: int, epochs: int, metrics: dict) -> None:
        history.append(dict(metrics))
        buf = tmpdir / "progress.tmp"
        torch.save(history, buf)
        os.replace(buf, tmpdir / "progress.pt")

    try:
        res = fit(
            data["config"], data["x"], data["train"], data["val"], init_state=data["init"],
            progress=progress, rank=rank, world=world,
        )  # fmt: skip
        if rank == 0:
            state = {k: v.detach().clone() for k, v in res.net.state_dict().items()}
            fields = {k: v for k, v in vars(res).items() if k != "net"}
            torch.save({"state": state, "fields": fields}, tmpdir / "result.tmp")
            os.replace(tmpdir / "result.tmp", tmpdir / "result.pt")
    finally:
        dist.destroy_process_group()
