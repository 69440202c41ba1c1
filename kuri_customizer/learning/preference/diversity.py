"""Diverse top-k: maximal marginal relevance with a near-duplicate cut (pure numpy).

Two kinds of near-duplicates are kept out of one list: items whose features have cosine
≥ ``max_similarity`` (imported items: content features), and built-in items that differ
only in a *variation* attribute of their recipe (:data:`VARIATIONS`: easing, palette, timbre,
tempo, and the per-item seeds and phases that follow from them), i.e. share an
:func:`attribute_groups` id.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

VARIATIONS = frozenset(
    {"easing", "palette", "timbre", "tempo", "phase", "seed", "f0", "duration", "events", "id"}
)
"""Recipe keys a variant of the same behavior differs in (not a different behavior)."""


def attribute_groups(behaviors: Sequence[Any]) -> np.ndarray:
    """Per behavior, an id shared exactly by the built-in behaviors whose recipes agree on
    every key but :data:`VARIATIONS`; shape (N,) int64. Imported behaviors (no recipe of
    ours) each get their own id."""
    ids: dict[tuple, int] = {}
    out = np.empty(len(behaviors), dtype=np.int64)
    for i, b in enumerate(behaviors):
        recipe = getattr(b, "recipe", None) or {}
        if getattr(b, "source", "") != "builtin" or not recipe:
            key: tuple = ("item", i)
        else:
            key = (str(b.ref.modality.value),) + tuple(
                sorted((k, repr(v)) for k, v in recipe.items() if k not in VARIATIONS)
            )
        out[i] = ids.setdefault(key, len(ids))
    return out


def diverse_top(
    scores: np.ndarray,
    unit: np.ndarray,
    allowed: np.ndarray,
    *,
    top: int,
    diversity: float,
    n_candidates: int,
    max_similarity: float,
    groups: np.ndarray | None = None,
) -> list[int]:
    """Indices of ``top`` items, good and unlike each other, best pick first.

    Greedy maximal marginal relevance (Carbonell & Goldstein 1998) over the ``n_candidates``
    best allowed items: each pick maximizes (1 − diversity)·z(score) − diversity·3·(max cosine
    similarity to the picks so far), and an item more similar than ``max_similarity`` to a
    pick is skipped. When the candidates run out first (they were near-duplicates of each
    other) the list is filled from further down the ranking, still without near-duplicates,
    and only then with near-duplicates.

    Args:
        scores: shape (N,), higher is better.
        unit: shape (N, d), unit-norm features (cosine similarity = dot product).
        allowed: shape (N,) bool, the items that may be picked.
        top: how many to pick (fewer only when fewer are allowed).
        diversity: 0 (by score only) … 1 (by dissimilarity only).
        n_candidates: how many of the best allowed items MMR considers.
        max_similarity: the near-duplicate cut.
        groups: shape (N,) ids (:func:`attribute_groups`); two picks never share one,
            except in the last resort below.
    """
    ids = np.flatnonzero(allowed)
    ranked = ids[np.argsort(-scores[ids], kind="stable")]
    cand = ranked[: max(n_candidates, top)]
    z = scores[cand]
    z = (z - z.mean()) / (z.std() + 1e-12)
    picked: list[int] = []
    max_sim = np.full(cand.size, -1.0)
    live = np.ones(cand.size, dtype=bool)
    while len(picked) < top and live.any():
        value = (1.0 - diversity) * z - diversity * 3.0 * np.maximum(max_sim, 0.0)
        value[~live] = -np.inf
        j = int(np.argmax(value))
        picked.append(j)
        live[j] = False
        sim = unit[cand] @ unit[cand[j]]
        max_sim = np.maximum(max_sim, sim)
        live &= sim < max_similarity
        if groups is not None:
            live &= groups[cand] != groups[cand[j]]
    chosen = [int(i) for i in cand[picked]]
    if len(chosen) < top:
        _fill(chosen, ranked[cand.size :], unit, top, max_similarity, groups)
        _fill(chosen, ranked, unit, top, None, None)
    return chosen


def _fill(
    chosen: list[int],
    ranked: np.ndarray,
    unit: np.ndarray,
    top: int,
    max_similarity: float | None,
    groups: np.ndarray | None,
) -> None:
    """Append items of ``ranked`` (best first) to ``chosen`` until it holds ``top``,
    skipping those more similar than ``max_similarity`` to one already chosen or sharing
    its group."""
    for i in ranked:
        if len(chosen) >= top:
            return
        i = int(i)
        if i in chosen:
            continue
        sim = float(np.max(unit[chosen] @ unit[i])) if chosen else -1.0
        if max_similarity is not None and sim >= max_similarity:
            continue
        if groups is not None and chosen and bool(np.any(groups[chosen] == groups[i])):
            continue
        chosen.append(i)
