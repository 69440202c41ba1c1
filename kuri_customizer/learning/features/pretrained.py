"""Default features before anyone has explored: self-supervised autoencoders of the library.

A seeded ``ae`` model per modality at d = :data:`DEFAULT_DIM`, trained on the built-in
library's own inputs (no download, nothing from the study) for fixed epochs
(:data:`PRETRAIN_EPOCHS`), so every install gets the same weights. They ship with the package
(:mod:`kuri_customizer.learning.features.shipped`, with the built-in library's features): at first use
the shipped file is installed as ``pretrained.<modality>.all.ae.d16`` in the data directory's
models folder, no training. Only when it does not fit (another built-in recipe or encoder-input
version, another size) is the model trained here at first use (seconds for kinetic and
auditory, about a minute for visual on 2 cores; see docs/clea.md), once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kuri_customizer.learning.features.inputs import INPUTS_VERSION, InputTable, library_inputs
from kuri_customizer.learning.features.models import (
    FeatureModel,
    current_version,
    load_file,
    load_model,
    model_name,
    save_model,
)
from kuri_customizer.learning.features.shipped import install_model, shipped_model_bytes
from kuri_customizer.learning.features.train import TrainConfig, train
from kuri_customizer.names import BUILTIN, Modality

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader

DEFAULT_DIM = 16
"""Feature size of the default features."""

PRETRAIN_EPOCHS: dict[Modality, int] = {
    Modality.KINETIC: 8,
    Modality.AUDITORY: 20,
    Modality.VISUAL: 4,
}
"""Autoencoder epochs per modality (one epoch = one pass over the library)."""

SCOPE = "pretrained"
_LOCK = threading.Lock()


def pretrained_name(modality: Modality, dim: int = DEFAULT_DIM) -> str:
    """Name of the default model of ``modality``."""
    return model_name(SCOPE, modality, None, "ae", dim)


def ensure_pretrained(
    data_dir: Path,
    lib: LibraryReader,
    modality: Modality,
    *,
    dim: int = DEFAULT_DIM,
    table: InputTable | None = None,
    epochs: int | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
) -> FeatureModel:
    """The default (self-supervised) model of ``modality``, trained now if it does not exist.

    Args:
        data_dir: the data directory.
        lib: the open library (its inputs are computed and cached if needed).
        modality: which modality.
        dim: feature size.
        table: the library's inputs if already loaded.
        epochs: override :data:`PRETRAIN_EPOCHS` (tests).
        progress: per-epoch callback.
    """
    with _LOCK:
        return _ensure(
            data_dir, lib, modality, dim=dim, table=table, epochs=epochs, progress=progress
        )


def train_default(
    table: InputTable,
    modality: Modality,
    *,
    dim: int = DEFAULT_DIM,
    epochs: int | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Train the default model on ``table`` (seed 0): (network, metadata without version)."""
    n_epochs = PRETRAIN_EPOCHS[modality] if epochs is None else int(epochs)
    config = TrainConfig(modality=modality, method="ae", dim=dim, epochs=n_epochs, seed=0)
    res = train(config, table.x, [], [], progress=progress)
    meta = {
        "name": pretrained_name(modality, dim),
        "scope": SCOPE,
        "signal": None,
        "source": "library",
        "user": None,
        "data_fingerprint": f"library:{table.version}",
        "library_version": table.version,
        "inputs_version": INPUTS_VERSION,
        "config": config.to_json(),
        "metrics": {
            "val_acc": None,
            "final_loss": res.history[-1]["loss"] if res.history else None,
            "epochs_run": len(res.history) - 1,
            "seconds": res.seconds,
            "history": res.history,
        },
    }
    return res.net, meta


def _ensure(
    data_dir: Path,
    lib: LibraryReader,
    modality: Modality,
    *,
    dim: int,
    table: InputTable | None,
    epochs: int | None,
    progress: Callable[[int, int, dict], None] | None,
) -> FeatureModel:
    name = pretrained_name(modality, dim)
    if current_version(Path(data_dir), name) is not None:
        m = load_model(Path(data_dir), name)
        if m.meta.get("inputs_version") == INPUTS_VERSION:
            return m
    if dim == DEFAULT_DIM and epochs is None:
        data = shipped_model_bytes(modality, lib.source_version(BUILTIN, modality))
        if data is not None:
            return load_file(install_model(Path(data_dir), name, data))
    table = table if table is not None else library_inputs(Path(data_dir), lib, modality)
    net, meta = train_default(table, modality, dim=dim, epochs=epochs, progress=progress)
    return save_model(Path(data_dir), net, meta)
