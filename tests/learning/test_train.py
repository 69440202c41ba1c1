"""Every method trains and its loss drops; seeded runs repeat exactly; early stopping."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.features.encoders import INPUT_SHAPES, METHODS, FeatureNet, make_net
from kuri_customizer.learning.features.train import TrainConfig, train
from kuri_customizer.learning.features.triplets import IndexedSet
from kuri_customizer.names import Modality

from .conftest import preference_sets, tiny_table


@pytest.mark.parametrize("method", [m for m in METHODS if m != "random"])
def test_kinetic_methods_loss_drops(method: str) -> None:
    table = tiny_table(Modality.KINETIC, n=40)
    sets = preference_sets(table, 24)
    cfg = TrainConfig(
        Modality.KINETIC, method=method, dim=8, epochs=8, batch_size=16, seed=0, patience=0
    )
    res = train(cfg, table.x, sets[:18], sets[18:])
    losses = [h["loss"] for h in res.history[1:]]
    assert len(losses) == 8 and all(math.isfinite(v) for v in losses)
    assert losses[-1] < losses[0]


@pytest.mark.parametrize("modality", [Modality.VISUAL, Modality.AUDITORY])
@pytest.mark.parametrize("method", ["clea+vae", "ae"])
def test_conv_methods_loss_drops(modality: Modality, method: str) -> None:
    table = tiny_table(modality, n=24)
    sets = preference_sets(table, 12, size=8)
    cfg = TrainConfig(modality, method=method, dim=8, epochs=4, batch_size=8, seed=0, patience=0)
    res = train(cfg, table.x, sets, [])
    losses = [h["loss"] for h in res.history[1:]]
    assert losses[-1] < losses[0]


def test_random_is_untrained_and_seeded() -> None:
    table = tiny_table(Modality.KINETIC, n=10)
    res = train(TrainConfig(Modality.KINETIC, method="random", dim=8, seed=3), table.x, [], [])
    ref = make_net(Modality.KINETIC, 8, "random", seed=3)
    assert all(
        torch.equal(a, b)
        for a, b in zip(res.net.state_dict().values(), ref.state_dict().values(), strict=True)
    )
    assert res.steps == 0


def test_deterministic_with_seed() -> None:
    table = tiny_table(Modality.KINETIC, n=30)
    sets = preference_sets(table, 16)
    cfg = TrainConfig(
        Modality.KINETIC, method="clea+vae", dim=8, epochs=3, batch_size=8, seed=5, patience=0
    )
    a = train(cfg, table.x, sets, [])
    b = train(cfg, table.x, sets, [])
    for (k, va), vb in zip(a.net.state_dict().items(), b.net.state_dict().values(), strict=True):
        assert torch.equal(va, vb), k
    x = torch.as_tensor(table.x.astype(np.float32))
    assert torch.equal(a.net.embed(x), a.net.embed(x))  # fixed GRU state: no randomness
    c = train(
        TrainConfig(Modality.KINETIC, method="clea+vae", dim=8, epochs=3, batch_size=8, seed=6),
        table.x,
        sets,
        [],
    )
    assert not torch.equal(a.net.embed(x), c.net.embed(x))


def test_clea_learns_and_early_stopping_keeps_best() -> None:
    table = tiny_table(Modality.KINETIC, n=60)
    sets = preference_sets(table, 60, users=6)
    cfg = TrainConfig(
        Modality.KINETIC, method="clea", dim=8, epochs=40, batch_size=32, seed=0, patience=5,
        selection="val",
    )  # fmt: skip
    res = train(cfg, table.x, sets[:45], sets[45:])
    accs = [h["val_acc"] for h in res.history]
    assert res.val_acc == max(accs) and res.val_acc > res.initial_val_acc + 0.1
    assert res.history[res.best_epoch]["val_acc"] == res.val_acc
    assert len(res.history) - 1 <= res.best_epoch + 5  # stopped `patience` epochs after the best


def test_embeddings_do_not_depend_on_batch() -> None:
    net = make_net(Modality.VISUAL, 8, "clea", seed=0)
    x = torch.rand(6, *INPUT_SHAPES[Modality.VISUAL])
    assert torch.allclose(net.embed(x)[:2], net.embed(x[:2]), atol=1e-5)


def test_bad_config() -> None:
    with pytest.raises(ValidationError, match="method"):
        TrainConfig(Modality.KINETIC, method="simclr")
    with pytest.raises(ValidationError, match="dim"):
        TrainConfig(Modality.KINETIC, dim=0)
    assert (
        TrainConfig(Modality.KINETIC).alpha == 2.0 and TrainConfig(Modality.VISUAL).kl_beta == 1.0
    )


def test_budget_is_steps_and_last_selection_keeps_the_final_state() -> None:
    table = tiny_table(Modality.KINETIC, n=60)
    sets = preference_sets(table, 60, users=6)
    cfg = TrainConfig(Modality.KINETIC, method="clea", dim=8, epochs=50, batch_size=32,
                      max_steps=7, val_every=3)  # fmt: skip
    res = train(cfg, table.x, sets[:45], sets[45:])
    assert res.steps == 7
    assert res.best_epoch == len(res.history) - 1  # the last epoch run is the one kept
    assert not math.isnan(res.history[-1]["val_acc"]) and res.val_acc == res.history[-1]["val_acc"]
    # validated every 3 epochs (and after the last) when the selection does not need more
    skipped = [h["epoch"] for h in res.history[1:-1] if math.isnan(h["val_acc"])]
    assert skipped and all(e % 3 for e in skipped)
    assert res.cpu_seconds > 0 and res.wall_seconds > 0 and not res.selected_untrained
    assert (
        TrainConfig(Modality.KINETIC).clock == "cpu"
        and TrainConfig(Modality.KINETIC).max_seconds is None
    )


def _sets_the_untrained_net_gets_right(net: FeatureNet, x: np.ndarray) -> list[IndexedSet]:
    """Validation sets {a, b} tried / {c, d} ignored with every triplet right for ``net``."""
    emb = net.embed(torch.as_tensor(x.astype(np.float32))).numpy()
    dist = ((emb[:, None] - emb[None]) ** 2).sum(-1)
    out = []
    for a in range(len(x)):
        order = np.argsort(dist[a])
        b, c = int(order[1]), int(order[-1])
        d = int(next(i for i in np.argsort(dist[c]) if i not in (a, b, c)))
        ok = all(dist[p, q] < dist[p, n] for p, q, ns in ((a, b, (c, d)), (b, a, (c, d)),
                 (c, d, (a, b)), (d, c, (a, b))) for n in ns)  # fmt: skip
        if ok:
            out.append(IndexedSet(np.array(sorted((a, b))), np.array(sorted((c, d))), f"v{a % 3}"))
    return out


def test_val_selection_of_epoch_zero_is_reported() -> None:
    table = tiny_table(Modality.KINETIC, n=60)
    sets = preference_sets(table, 60, users=6)
    # held-out sets the untrained network already gets 100 % right: no epoch can beat epoch 0
    val = _sets_the_untrained_net_gets_right(make_net(Modality.KINETIC, 8, "clea", seed=0), table.x)
    assert len(val) >= 5
    cfg = TrainConfig(Modality.KINETIC, method="clea", dim=8, epochs=6, batch_size=32, seed=0,
                      selection="val", patience=0)  # fmt: skip
    res = train(cfg, table.x, sets, val)
    assert res.initial_val_acc == 1.0
    assert res.best_epoch == 0 and res.selected_untrained and res.steps > 0
    ref = make_net(Modality.KINETIC, 8, "clea", seed=0)
    assert all(torch.equal(a, b) for a, b in zip(res.net.state_dict().values(),
                                                  ref.state_dict().values(), strict=True))  # fmt: skip
    last = train(replace(cfg, selection="last"), table.x, sets, val)
    assert not last.selected_untrained and last.best_epoch == 6


def test_bad_budget_config() -> None:
    with pytest.raises(ValidationError, match="selection"):
        TrainConfig(Modality.KINETIC, selection="best")
    with pytest.raises(ValidationError, match="max_steps"):
        TrainConfig(Modality.KINETIC, max_steps=-1)
    with pytest.raises(ValidationError, match="val_every"):
        TrainConfig(Modality.KINETIC, val_every=0)
