"""Known-truth attributes of library behaviors, from their recipes; and the bag-of-tags baseline.

    refs, A, columns = recipe_attributes(lib, Modality.KINETIC)   # A: (N, a) float32

A simulated user's hidden preference acts on these attributes (see ``simulated.py``), so the
truth is known. Because the tags describe the same recipes, the bag of tags
(:func:`kuri_customizer.learning.features.tagfeatures.tag_features`) gives the tag-only baseline the
evaluation reports beside the learned features.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.learning.features.tagfeatures import tag_features
from kuri_customizer.names import BehaviorRef, Modality, parse_modality

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader

MAX_CATEGORIES = 32
"""A recipe field with more distinct values keeps its 32 most frequent ones (plus "other")."""


def _flatten(recipe: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts → dotted keys; lists of numbers → one key per element (``k[0]``)."""
    out: dict[str, Any] = {}
    for key, value in recipe.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, prefix=f"{name}."))
        elif isinstance(value, (list, tuple)):
            if len(value) <= 8 and all(isinstance(v, (int, float, str, bool)) for v in value):
                for i, v in enumerate(value):
                    out[f"{name}[{i}]"] = v
        elif isinstance(value, (int, float, str, bool)) or value is None:
            out[name] = value
    return out


def attributes_from_recipes(
    recipes: Sequence[Mapping[str, Any]], *, max_categories: int = MAX_CATEGORIES
) -> tuple[np.ndarray, list[str]]:
    """Turn recipes into a numeric attribute matrix.

    Strings, booleans and integers with at most ``max_categories`` distinct values become
    one-hot columns (``key=value``); other numbers become one z-scored column each. Fields that
    never vary are dropped. Keys that look like identifiers (``id``, ``seed``, ``path``...)
    are skipped: they carry no perceivable attribute.

    Args:
        recipes: one recipe dict per behavior, length N.
        max_categories: cap on one-hot columns per field (rarer values share ``key=other``).

    Returns:
        ``(A, columns)``: A of shape (N, a) float32, and the a column names.
    """
    flat = [_flatten(r) for r in recipes]
    keys = sorted({k for f in flat for k in f})
    skip = {"id", "seed", "path", "file", "name", "index", "version"}
    cols: list[np.ndarray] = []
    names: list[str] = []
    n = len(flat)
    for key in keys:
        if key.split(".")[-1].split("[")[0].lower() in skip:
            continue
        values = [f.get(key) for f in flat]
        present = [v for v in values if v is not None]
        distinct = set(map(repr, present))
        if len(distinct) <= 1:
            continue
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present)
        is_float = numeric and any(
            isinstance(v, float) and not float(v).is_integer() for v in present
        )
        if numeric and (is_float or len(distinct) > max_categories):
            x = np.array([float(v) if v is not None else np.nan for v in values])
            mean, std = np.nanmean(x), np.nanstd(x)
            col = np.nan_to_num((x - mean) / (std if std > 0 else 1.0), nan=0.0)
            cols.append(col)
            names.append(key)
            continue
        counts = Counter(repr(v) for v in present)
        kept = [c for c, _ in counts.most_common(max_categories)]
        for cat in kept:
            cols.append(np.array([1.0 if repr(v) == cat else 0.0 for v in values]))
            names.append(f"{key}={cat.strip(chr(39))}")
        if len(counts) > len(kept):
            kept_set = set(kept)
            cols.append(
                np.array(
                    [1.0 if v is not None and repr(v) not in kept_set else 0.0 for v in values]
                )
            )
            names.append(f"{key}=other")
    if not cols:
        return np.zeros((n, 0), dtype=np.float32), []
    return np.stack(cols, axis=1).astype(np.float32), names


def recipe_attributes(
    lib: LibraryReader, modality: Modality | str, *, collection: str | None = None
) -> tuple[list[BehaviorRef], np.ndarray, list[str]]:
    """Attributes of every behavior of one modality of a library (``open_library``'s object).

    Uses ``lib.refs(modality)`` and ``lib.get(ref).recipe`` (falls back to the tags as one-hot
    attributes when the recipes carry nothing usable).

    Returns:
        ``(refs, A, columns)``: refs in id order, A of shape (N, a) float32, column names.

    Raises:
        KuriError: when the library holds no behavior of ``modality``.
    """

    mod = parse_modality(modality)
    refs = list(lib.refs(mod, collection=collection)) if collection else list(lib.refs(mod))
    if not refs:
        raise KuriError(f"library: no {mod.value} behaviors; build the library first")
    records = lib.get_many(refs)
    A, cols = attributes_from_recipes([dict(b.recipe or {}) for b in records])
    if A.shape[1] == 0:
        tags_a, vocab = tag_features([b.tags for b in records], min_count=1)
        A, cols = (tags_a > 0).astype(np.float32), [f"tag={t}" for t in vocab]
    return refs, A, cols


def library_tags(lib: LibraryReader, refs: Sequence[BehaviorRef]) -> list[tuple[str, ...]]:
    """The tags of each of ``refs`` (for
    :func:`~kuri_customizer.learning.features.tagfeatures.tag_features`)."""
    return [tuple(lib.get(r).tags) for r in refs]
