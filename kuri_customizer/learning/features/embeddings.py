"""Features of the whole library under one model, cached per (model weights, library version).

    refs, feats = library_embeddings(data_dir, lib, Modality.KINETIC)            # default model
    refs, feats = library_embeddings(data_dir, lib, "kinetic", model="population.kinetic.all.clea.d16")

The default model (``model=None``) is, in order: the user's personal model for the signal, the
user's model for all signals, the population model for the signal, the population model for
all signals, and finally the self-supervised default
(:func:`kuri_customizer.learning.features.pretrained.ensure_pretrained`: shipped with the package, or
produced at first use when the shipped one does not fit). Under the shipped default model the
built-in library's features are the shipped ones (:mod:`kuri_customizer.learning.features.shipped`): no
encoder inputs are computed.

Cache: ``cache/learning/emb-<model key>-<library version>.npz`` on disk and a small in-memory
cache; the key holds the model's version and file digest, so a new model version (a swap by
the background trainer, a new ``train`` run) is embedded afresh on the next call.
"""

from __future__ import annotations

import io
import json
import threading
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kuri_customizer import paths
from kuri_customizer.learning.features.inputs import InputTable, library_inputs
from kuri_customizer.learning.features.models import (
    FeatureModel,
    find_current,
    load_model,
    user_scope,
)
from kuri_customizer.learning.features.shipped import shipped_features
from kuri_customizer.names import BehaviorRef, Modality, Signal, parse_modality, parse_signal

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader

_MEMORY: OrderedDict[tuple[str, str, str], tuple[list[BehaviorRef], np.ndarray]] = OrderedDict()
_MEMORY_SIZE = 12
_LOCK = threading.Lock()


def default_model(
    data_dir: Path,
    lib: LibraryReader,
    modality: Modality | str,
    *,
    user: str | None = None,
    signal: Signal | str | None = None,
) -> FeatureModel:
    """The features the app uses for (user, signal, modality) now (see the module docstring)."""
    root = Path(data_dir)
    m = parse_modality(modality)
    sig = None if signal is None else parse_signal(signal)
    scopes = ([user_scope(user)] if user else []) + ["population"]
    for scope in scopes:
        for s in ([sig] if sig else []) + [None]:
            found = find_current(root, scope=scope, modality=m, signal=s)
            if found is not None:
                return found
    from kuri_customizer.learning.features.pretrained import ensure_pretrained

    return ensure_pretrained(root, lib, m)


def _as_model(data_dir: Path, model: FeatureModel | str | Path) -> FeatureModel:
    return model if isinstance(model, FeatureModel) else load_model(Path(data_dir), model)


def embed_table(model: FeatureModel, table: InputTable) -> np.ndarray:
    """Features of every row of ``table``, shape (N, d), float32."""
    if model.modality is not table.modality:
        raise ValueError(
            f"model {model.name} encodes {model.modality.value}, not {table.modality.value}"
        )
    return model.embed(table.x)


def _cache_file(data_dir: Path, key: str, lib_version: str) -> Path:
    safe = "".join(c if c.isalnum() or c in "-_.@+" else "_" for c in f"{key}-{lib_version}")
    return paths.cache_dir(Path(data_dir)) / "learning" / f"emb-{safe}.npz"


def library_embeddings(
    data_dir: Path,
    lib: LibraryReader,
    modality: Modality | str,
    model: FeatureModel | str | Path | None = None,
    *,
    user: str | None = None,
    signal: Signal | str | None = None,
) -> tuple[list[BehaviorRef], np.ndarray]:
    """Every behavior of ``modality`` in ``lib`` and its features under ``model``.

    Args:
        data_dir: the data directory (models and caches).
        lib: the open library.
        modality: which modality.
        model: a loaded model, a model name (``NAME`` / ``NAME@N``), a file path, or None for
            :func:`default_model` of (``user``, ``signal``).
        user: picks the personal model when ``model`` is None.
        signal: picks the per-signal model when ``model`` is None.

    Returns:
        (refs in library order, features of shape (len(refs), d), float32). Do not modify the
        array in place: it is shared with the cache.
    """
    root = Path(data_dir)
    m = parse_modality(modality)
    fm = (
        default_model(root, lib, m, user=user, signal=signal)
        if model is None
        else _as_model(root, model)
    )
    if fm.modality is not m:
        raise ValueError(f"model {fm.name} encodes {fm.modality.value}, not {m.value}")
    version = str(lib.version)
    mkey = (str(root), fm.key, version)
    with _LOCK:
        hit = _MEMORY.get(mkey)
        if hit is not None:
            _MEMORY.move_to_end(mkey)
            return hit
    path = _cache_file(root, fm.key, version)
    result: tuple[list[BehaviorRef], np.ndarray] | None = None
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                refs = [BehaviorRef.parse(r) for r in json.loads(str(z["refs"]))]
                result = (refs, z["feats"].astype(np.float32))
        except (OSError, ValueError, KeyError):
            path.unlink(missing_ok=True)
    if result is None and fm.meta.get("source") == "shipped":
        refs = list(lib.refs(m))
        shipped = shipped_features(m, fm.digest, refs)
        if shipped is not None:  # the built-in library under the shipped model: no inputs
            result = (refs, shipped)
    if result is None:
        table = library_inputs(root, lib, m)
        feats = embed_table(fm, table)
        buf = io.BytesIO()
        np.savez(buf, feats=feats, refs=np.array(json.dumps([str(r) for r in table.refs])))
        paths.atomic_write_bytes(path, buf.getvalue())
        result = (list(table.refs), feats)
    result[1].setflags(write=False)
    with _LOCK:
        _MEMORY[mkey] = result
        while len(_MEMORY) > _MEMORY_SIZE:
            _MEMORY.popitem(last=False)
    return result


def clear_memory_cache() -> None:
    """Forget the in-memory embeddings (the disk cache stays)."""
    with _LOCK:
        _MEMORY.clear()
