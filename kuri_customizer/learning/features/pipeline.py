"""One training run end to end: gather sets, index them, split, train, save a versioned model.

    model, summary = train_model(data_dir, lib, modality=Modality.KINETIC, method="clea",
                                 source="study", study_dir=Path("../shared/clea-study"))

This is what ``kuri-customizer train`` runs for each (modality, signal) it is asked for.
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from kuri_customizer.errors import KuriError
from kuri_customizer.learning.features.data import (
    fingerprint,
    gather_sets,
    index_sets,
    split_by_user,
)
from kuri_customizer.learning.features.inputs import INPUTS_VERSION, InputTable, library_inputs
from kuri_customizer.learning.features.models import (
    FeatureModel,
    model_name,
    save_model,
    user_scope,
)
from kuri_customizer.learning.features.train import ProgressFn, TrainConfig, train
from kuri_customizer.names import Modality, Signal
from kuri_customizer.store import Store

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


def train_model(
    data_dir: Path,
    lib: LibraryReader,
    *,
    modality: Modality,
    method: str = "clea",
    dim: int = 16,
    signal: Signal | None = None,
    source: str = "study",
    study_dir: Path | None = None,
    user: str | None = None,
    include_queries: bool = True,
    collection: str | None = None,
    epochs: int = 100,
    nproc: int = 1,
    seed: int = 0,
    val_fraction: float = 0.25,
    patience: int = 30,
    max_seconds: float | None = None,
    selection: str = "val",
    max_steps: int | None = None,
    scope: str | None = None,
    init: FeatureModel | None = None,
    table: InputTable | None = None,
    progress: ProgressFn | None = None,
    save: bool = True,
) -> tuple[FeatureModel, dict[str, Any]]:
    """Train one feature model and (when ``save``) write it as the next version of its name.

    Args:
        data_dir: the data directory (inputs cache, database, models).
        lib: the open library.
        modality, method, dim, signal: what to train (signal None = one model for all signals).
        source: ``study``, ``local`` or ``both`` (see :mod:`kuri_customizer.learning.features.data`).
        study_dir: the study folder for ``study`` / ``both``.
        user: local sets of this user only; a ``local`` run for one user is that user's
            personal model.
        include_queries: train on 3-option query sets too.
        collection: where the study's visual/auditory ids resolve (default ``study``).
        epochs, nproc, seed, val_fraction, patience, max_seconds, selection, max_steps:
            training settings (``learning.features.train.TrainConfig``; budgets in epochs/steps, the
            optional time cap in CPU seconds).
        scope: model scope (default ``user-<user>`` for a one-user local run, else
            ``population``).
        init: a model to start from (fine-tuning; same modality and size).
        table: the library's inputs if already loaded.
        progress: per-epoch callback.
        save: write the model file (False: return an unsaved model, ``path`` None).

    Returns:
        (the model, a JSON-ready summary: name, version, sets, metrics).

    Raises:
        KuriError: no usable presented set for a method that needs them.
    """
    root = Path(data_dir)
    table = table if table is not None else library_inputs(root, lib, modality)
    with contextlib.ExitStack() as stack:
        # the local sets are the store's: open it only for them (a study run creates nothing)
        events = stack.enter_context(Store.open(root)) if source in ("local", "both") else None
        sets = gather_sets(
            source=source, modality=modality, signal=signal, study_dir=study_dir, events=events,
            user=user, include_queries=include_queries, collection=collection,
        )  # fmt: skip
    indexed = index_sets(sets, table)
    train_sets, val_sets, held = split_by_user(indexed.sets, val_fraction=val_fraction, seed=seed)
    config = TrainConfig(
        modality=modality, method=method, dim=dim, signal=signal, epochs=epochs, seed=seed,
        nproc=nproc, patience=patience, max_seconds=max_seconds, selection=selection,
        max_steps=max_steps,
    )  # fmt: skip
    if config.method.startswith("clea") and not train_sets:
        where = f"{source} data" + (f" of user {user}" if user else "")
        raise KuriError(
            f"train {modality.value}/{signal.value if signal else 'all'}: no presented set with a "
            f"possible triplet in the {where} ({len(sets)} sets, {indexed.dropped_refs} options not "
            "in the library; visual/auditory study ids need --collection with the study's assets)"
        )
    init_state = None
    if init is not None:
        if init.modality is not modality or init.dim != dim:
            raise KuriError(
                f"--init {init.name}: encodes {init.modality.value} d={init.dim}, need {modality.value} d={dim}"
            )
        init_state = {k: v.clone() for k, v in init.net.state_dict().items()}
    result = train(config, table.x, train_sets, val_sets, init_state=init_state, progress=progress)
    scope = scope or (user_scope(user) if (user and source == "local") else "population")
    name = model_name(scope, modality, signal, method, dim)

    def clean(v: float) -> float | None:
        return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)

    metrics = {
        "val_acc": clean(result.val_acc),
        "initial_val_acc": clean(result.initial_val_acc),
        "best_epoch": result.best_epoch,
        "epochs_run": len(result.history) - 1,
        "steps": result.steps,
        "seconds": result.seconds,
        "cpu_seconds": result.cpu_seconds,
        "wall_seconds": result.wall_seconds,
        "selected_untrained": result.selected_untrained,
        "history": [
            {k: clean(v) if k != "epoch" else v for k, v in h.items()} for h in result.history
        ],
    }
    meta = {
        "name": name,
        "scope": scope,
        "signal": signal.value if signal else None,
        "source": source,
        "study_dir": str(Path(study_dir).resolve()) if study_dir and source != "local" else None,
        "user": user,
        "data_fingerprint": fingerprint(sets, source, include_queries, collection),
        "library_version": table.version,
        "inputs_version": INPUTS_VERSION,
        "config": {
            **config.to_json(),
            "include_queries": include_queries,
            "val_fraction": val_fraction,
        },
        "n_sets": len(sets),
        "n_train_sets": len(train_sets),
        "n_val_sets": len(val_sets),
        "held_out_users": held,
        "init": init.key if init is not None else None,
        "torch": str(torch.__version__),
        "metrics": metrics,
    }
    if save:
        model = save_model(root, result.net, meta)
    else:
        model = FeatureModel(
            {**meta, "version": 0, "modality": modality.value, "method": method, "dim": dim},
            result.net,
        )
    summary = {
        "name": model.name,
        "version": model.version,
        "path": str(model.path) if model.path else None,
        "modality": modality.value,
        "signal": signal.value if signal else "all",
        "method": method,
        "dim": dim,
        "sets": {"total": len(sets), "train": len(train_sets), "val": len(val_sets),
                 "unusable": indexed.dropped_sets, "options_not_in_library": indexed.dropped_refs},
        "held_out_users": held,
        "metrics": {k: v for k, v in metrics.items() if k != "history"},
    }  # fmt: skip
    return model, summary
