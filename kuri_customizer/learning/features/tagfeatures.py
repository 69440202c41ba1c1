"""Tag features: what a behavior is *called*, next to what it looks, sounds or moves like.

    refs, f = tag_embeddings(lib, "auditory")          # (N, 16), library order
    refs, f = hybrid_features(refs, content, lib, "auditory")

The encoders (CLEA, the self-supervised default) see a behavior's content; a user may prefer an
attribute the content features do not separate linearly (study 1's sounds tagged "bell" lie
near the centre of the autoencoder's feature cloud, where no linear reward can rank them
first). The tags say it outright. :func:`tag_embeddings` is a latent-semantic embedding of the
tags (Deerwester et al. 1990): a TF-IDF bag of tags reduced to ``dim`` dimensions by a seeded
randomized SVD (Halko, Martinsson & Tropp 2011), so tags that occur together share directions
and a preference for one of them is a direction a linear reward can learn.
:func:`hybrid_features` puts both blocks side by side, each centered and scaled to mean row
norm 1 so neither drowns the other. Rare tags (on fewer than ``min_count`` behaviors, or beyond
the ``dim`` strongest directions) are left to the search box.
"""

from __future__ import annotations

import math
import threading
from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.catalog import _COLUMNS, Library, _behavior
from kuri_customizer.names import BehaviorRef, Modality, parse_modality

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader

TAG_DIM = 32
"""Dimensions of the tag block of the app's features."""

_CACHE: dict[tuple[str, str, int, int], tuple[list[BehaviorRef], np.ndarray]] = {}
_RECORDS: dict[tuple[str, str, int, int], tuple[list[BehaviorRef], list[Any]]] = {}
_LOCK = threading.Lock()


def modality_records(
    lib: LibraryReader, modality: Modality | str
) -> tuple[list[BehaviorRef], list[Any]]:
    """Every behavior of ``modality`` (library order) and its record, read in one query and
    cached in memory per (library, version, modality); do not modify the lists."""
    m = parse_modality(modality)
    key = (f"{id(lib)}:{lib.version}", m.value, -1, -1)
    with _LOCK:
        hit = _RECORDS.get(key)
    if hit is not None:
        return hit

    refs = lib.refs(m)
    recs: list[Any] | None = None
    if isinstance(lib, Library):  # one query instead of one per behavior
        rows = lib.execute(
            f"SELECT {_COLUMNS} FROM lib_behaviors WHERE modality=? "
            "ORDER BY coll_order, collection, id",
            (m.value,),
        )
        recs = [_behavior(r) for r in rows]
        if [b.ref for b in recs] != list(refs):
            recs = None
    if recs is None:
        recs = list(lib.get_many(refs))
    result = (list(refs), recs)
    with _LOCK:
        _RECORDS[key] = result
    return result


def tag_features(
    tag_lists: Sequence[Sequence[str]], *, min_count: int = 2, max_tags: int = 512
) -> tuple[np.ndarray, list[str]]:
    """Bag-of-tags features: one 0/1 column per tag, rows L2-normalized.

    Args:
        tag_lists: the tags of each behavior, length N.
        min_count: tags on fewer behaviors are dropped (they cannot generalize).
        max_tags: keep at most this many of the most frequent tags.

    Returns:
        ``(F, vocabulary)``: F of shape (N, t) float32 with unit (or zero) rows.
    """
    counts = Counter(t for tags in tag_lists for t in set(tags))
    # ties broken by name: most_common alone would follow set order, which string hashing
    # randomizes per process (a different vocabulary, and projection, in every run)
    ranked = sorted(counts.items(), key=lambda tc: (-tc[1], tc[0]))[:max_tags]
    vocab = [t for t, c in ranked if c >= min_count]
    index = {t: i for i, t in enumerate(vocab)}
    feats = np.zeros((len(tag_lists), len(vocab)), dtype=np.float32)
    for row, tags in enumerate(tag_lists):
        for t in tags:
            j = index.get(t)
            if j is not None:
                feats[row, j] = 1.0
    norms = np.linalg.norm(feats, axis=1, keepdims=True)
    return feats / np.where(norms > 0, norms, 1.0), vocab


def tfidf_bag(tag_lists: Sequence[Sequence[str]], *, min_count: int = 2) -> tuple[Any, list[str]]:
    """TF-IDF bag of tags, rows L2-normalized: ``(F (N, t) sparse CSR, vocabulary)``.

    A tag's weight is log(N / df) (df: how many behaviors carry it); tags on fewer than
    ``min_count`` behaviors or on all of them carry nothing and are dropped.
    """
    import scipy.sparse

    n = len(tag_lists)
    df = Counter(t for tags in tag_lists for t in set(tags))
    vocab = sorted(t for t, c in df.items() if min_count <= c < n)
    index = {t: j for j, t in enumerate(vocab)}
    idf = np.array([math.log(n / df[t]) for t in vocab])
    rows, cols, vals = [], [], []
    for i, tags in enumerate(tag_lists):
        js = sorted({index[t] for t in tags if t in index})
        if js:
            w = idf[js]
            rows.extend([i] * len(js))
            cols.extend(js)
            vals.extend(w / np.linalg.norm(w))
    bag = scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(n, len(vocab)))
    return bag, vocab


def random_projection(x: np.ndarray, dim: int, *, seed: int) -> np.ndarray:
    """Gaussian random projection (N, t) → (N, dim) with entries N(0, 1/dim); seeded."""
    x = np.asarray(x, dtype=np.float64)
    g = np.random.default_rng(seed).standard_normal((x.shape[1], dim)) / np.sqrt(dim)
    return x @ g


def randomized_svd_rows(
    x: Any, dim: int, *, rng: np.random.Generator, n_iter: int = 4
) -> np.ndarray:
    """The rows of ``x`` (N, t; dense or sparse) in its top-``dim`` singular directions: U·S.

    Randomized range finder with ``n_iter`` power iterations (Halko et al. 2011, alg. 4.4);
    signs fixed so each column's largest-magnitude entry is positive (deterministic output).
    Returns shape (N, dim); columns beyond the rank of ``x`` are (numerically) zero.
    """
    n, t = x.shape
    k = min(dim, n, t)
    out = np.zeros((n, dim))
    if k == 0:
        return out
    q = np.linalg.qr(x @ rng.standard_normal((t, min(k + 8, t))))[0]
    for _ in range(n_iter):
        q = np.linalg.qr(x.T @ q)[0]
        q = np.linalg.qr(x @ q)[0]
    u_small, s, _ = np.linalg.svd(np.asarray((x.T @ q).T), full_matrices=False)
    us = (q @ u_small[:, :k]) * s[:k]
    big = np.argmax(np.abs(us), axis=0)
    us *= np.where(us[big, np.arange(k)] < 0, -1.0, 1.0)
    out[:, :k] = us
    return out


def tag_embeddings(
    lib: LibraryReader, modality: Modality | str, *, dim: int = TAG_DIM, seed: int = 0
) -> tuple[list[BehaviorRef], np.ndarray]:
    """Every behavior of ``modality`` (library order) and its tag embedding, (N, dim) float32.

    Cached in memory per (library, version, modality, dim, seed); do not modify the array.
    """
    m = parse_modality(modality)
    key = (f"{id(lib)}:{lib.version}", m.value, int(dim), int(seed))
    with _LOCK:
        hit = _CACHE.get(key)
    if hit is not None:
        return hit
    refs, recs = modality_records(lib, m)
    tags = [b.tags for b in recs]
    bag, _ = tfidf_bag(tags)
    emb = randomized_svd_rows(bag, dim, rng=np.random.default_rng(seed)).astype(np.float32)
    emb.setflags(write=False)
    result = (refs, emb)
    with _LOCK:
        _CACHE[key] = result
    return result


def balanced(feats: np.ndarray) -> np.ndarray:
    """Centered and scaled to mean row norm 1 (an all-constant block stays zero)."""
    f = np.asarray(feats, dtype=np.float64)
    f = f - f.mean(axis=0, keepdims=True)
    scale = float(np.mean(np.linalg.norm(f, axis=1))) if f.shape[0] else 0.0
    return f / scale if scale > 0 else f


def hybrid_features(
    refs: Sequence[BehaviorRef],
    content: np.ndarray,
    lib: LibraryReader,
    modality: Modality | str,
    *,
    dim: int = TAG_DIM,
) -> np.ndarray:
    """[content | tags] for ``refs``, each block balanced: shape (N, d + dim), float32."""
    tag_refs, tag = tag_embeddings(lib, modality, dim=dim)
    row = {r: i for i, r in enumerate(tag_refs)}
    missing = [r for r in refs if r not in row]
    if missing:
        raise ValidationError(f"tag features: {missing[0]} is not in the library")
    tag_rows = tag[[row[r] for r in refs]]
    return np.hstack([balanced(content), balanced(tag_rows)]).astype(np.float32)
