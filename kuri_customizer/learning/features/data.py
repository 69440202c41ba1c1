"""Training data for CLEA: presented sets from the study, the local database, or both.

- ``study``: the study's exploration table (:func:`kuri_customizer.learning.study.load_explorations`),
  de-duplicated. Kinetic study ids are builtin ids; visual and auditory study ids resolve in
  the collection named by ``collection`` (imported with the study's numbering).
- ``local``: every presented set the store logged (``search``, ``query`` and ``suggestions``
  lists; ``ranking`` lists are not exploration), of all users or one.
- ``both``: the union.

Weighting: every presented set weighs the same (the trainer draws the same number of triplets
from each per epoch), whatever its size or source; the study's repeated rows count once.
3-option query sets are trained on by default (``include_queries``) — the published table
holds them and the authors' models were trained on them; pass ``include_queries=False`` for the
paper's stricter reading (search-interface tries only).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.learning.features.inputs import InputTable
from kuri_customizer.learning.features.triplets import IndexedSet
from kuri_customizer.learning.study import DEFAULT_COLLECTIONS, ExplorationSet, load_explorations
from kuri_customizer.names import Modality, Signal

SOURCES = ("study", "local", "both")
LOCAL_CONTEXTS = {"search": "search", "suggestions": "search", "query": "query"}
"""Store contexts used for training → the set's kind."""


def local_sets(
    events: Any,
    *,
    user: str | None = None,
    modality: Modality | None = None,
    signal: Signal | None = None,
) -> list[ExplorationSet]:
    """The presented sets ``events`` logged (oldest first) as :class:`ExplorationSet`.

    ``events`` is the store's read side (``presented_sets(user=, signal=, modality=)``, as
    :class:`~kuri_customizer.store.queries.StoreReads` has it); the caller opens and closes
    it. ``line`` holds the store's presented-set id; sets nobody tried from are kept (they give
    no triplet and are dropped when indexed).
    """
    rows = events.presented_sets(user=user, signal=signal, modality=modality)
    out = []
    for r in rows:
        kind = LOCAL_CONTEXTS.get(r.context)
        if kind is None:
            continue
        out.append(
            ExplorationSet(
                user=r.user,
                signal=r.signal,
                modality=r.modality,
                explored=tuple(r.explored),
                ignored=tuple(r.ignored),
                kind=kind,
                line=int(r.id),
            )
        )
    return out


def gather_sets(
    *,
    source: str,
    modality: Modality,
    signal: Signal | None = None,
    study_dir: Path | None = None,
    events: Any = None,
    user: str | None = None,
    include_queries: bool = True,
    collection: str | None = None,
) -> list[ExplorationSet]:
    """The presented sets a run trains and validates on.

    Args:
        source: ``study``, ``local`` or ``both``.
        modality: keep this modality's sets.
        signal: keep this signal's sets (None = all).
        study_dir: the study folder (``study`` / ``both``).
        events: the store's read side the local sets come from (``local`` / ``both``; see
            :func:`local_sets`).
        user: local sets of this user only (None = every user).
        include_queries: keep 3-option query sets.
        collection: collection the study's visual/auditory ids resolve in (default ``study``).

    Raises:
        KuriError: a needed folder was not given.
    """
    if source not in SOURCES:
        raise ValidationError(f"source: unknown {source!r}; expected one of {', '.join(SOURCES)}")
    sets: list[ExplorationSet] = []
    if source in ("study", "both"):
        if study_dir is None:
            raise KuriError("--study DIR: needed for --source study/both (the study's folder)")
        cols = dict(DEFAULT_COLLECTIONS)
        if collection:
            cols[Modality.VISUAL] = cols[Modality.AUDITORY] = collection
        sets += load_explorations(Path(study_dir), collections=cols)
    if source in ("local", "both"):
        if events is None:
            raise KuriError("data directory: needed for --source local/both")
        sets += local_sets(events, user=user, modality=modality, signal=signal)
    kinds = {"search", "query"} if include_queries else {"search"}
    return [
        s
        for s in sets
        if s.modality is modality and (signal is None or s.signal is signal) and s.kind in kinds
    ]


@dataclass(frozen=True)
class IndexedData:
    """Sets mapped onto an input table."""

    sets: list[IndexedSet]
    """Sets that can give a triplet, as row indices."""
    dropped_refs: int
    """Options that are not in the library (their set keeps its other options)."""
    dropped_sets: int
    """Sets left with no possible triplet."""


def index_sets(sets: Sequence[ExplorationSet], table: InputTable) -> IndexedData:
    """Map each set's refs to rows of ``table``; refs missing from the library are dropped."""
    index = table.index()
    out: list[IndexedSet] = []
    missing = dropped = 0
    for s in sets:
        ex = [index[r] for r in s.explored if r in index]
        ig = [index[r] for r in s.ignored if r in index]
        missing += s.size - len(ex) - len(ig)
        ex_set = set(ex)
        ig = [i for i in ig if i not in ex_set]
        item = IndexedSet(
            np.array(sorted(ex_set), dtype=np.int64),
            np.array(sorted(set(ig)), dtype=np.int64),
            s.user,
        )
        if item.can_sample:
            out.append(item)
        else:
            dropped += 1
    return IndexedData(out, missing, dropped)


def split_by_user(
    sets: Sequence[IndexedSet], *, val_fraction: float = 0.25, seed: int = 0
) -> tuple[list[IndexedSet], list[IndexedSet], list[str]]:
    """Seeded split by person: the sets of ``round(val_fraction·users)`` held-out users validate.

    With a single user, the last ``val_fraction`` of that user's sets (in the given order —
    oldest first for the store) are held out instead.

    Returns:
        (train sets, validation sets, held-out users).
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValidationError(f"val_fraction: must be in [0, 1), got {val_fraction}")
    users = sorted({s.user for s in sets})
    if val_fraction == 0 or not sets:
        return list(sets), [], []
    if len(users) == 1:
        k = max(1, int(round(val_fraction * len(sets)))) if len(sets) > 1 else 0
        return list(sets[: len(sets) - k]), list(sets[len(sets) - k :]), []
    rng = np.random.default_rng(seed)
    n_val = min(len(users) - 1, max(1, int(round(val_fraction * len(users)))))
    held = sorted(str(u) for u in rng.permutation(users)[:n_val])
    held_set = set(held)
    return (
        [s for s in sets if s.user not in held_set],
        [s for s in sets if s.user in held_set],
        held,
    )


def fingerprint(sets: Sequence[ExplorationSet], *extra: object) -> str:
    """A short hash of the sets' contents (and ``extra`` settings): the model's data fingerprint."""
    h = hashlib.sha256()
    for s in sets:
        h.update(
            json.dumps(
                [s.user, s.signal.value, s.modality.value, s.kind, [str(r) for r in s.explored],
                 [str(r) for r in s.ignored]]
            ).encode()
        )  # fmt: skip
    h.update(json.dumps([str(e) for e in extra]).encode())
    return h.hexdigest()[:16]
