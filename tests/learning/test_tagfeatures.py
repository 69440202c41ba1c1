"""Tag features: TF-IDF bag, randomized SVD, the hybrid [content | tags] block."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pytest

from kuri_customizer.errors import ValidationError
from kuri_customizer.learning.features.tagfeatures import (
    balanced,
    hybrid_features,
    randomized_svd_rows,
    tag_embeddings,
    tfidf_bag,
)
from kuri_customizer.library.records import AuditoryData, Behavior
from kuri_customizer.names import BehaviorRef, Modality

WORDS = ("bell", "chirp", "buzz", "whoosh", "click", "hum", "beep", "ping")


class FakeLibrary:
    """A :class:`~kuri_customizer.library.protocols.LibraryReader` of silent sounds whose
    records carry the tags (tag_embeddings reads refs, get_many and version)."""

    def __init__(self, n: int, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.version = f"fake-{seed}"
        self.kind = rng.integers(0, len(WORDS), n)
        self.tags = {
            BehaviorRef.builtin(Modality.AUDITORY, i): (
                WORDS[k],
                "sound",
                ("bright", "dark")[i % 2],
                f"only-{i}",  # on one behavior: dropped
            )
            for i, k in enumerate(self.kind)
        }
        self.calls = 0

    def refs(self, modality: Modality | str, *, collection: str | None = None) -> list[BehaviorRef]:
        return list(self.tags)

    def get(self, ref: BehaviorRef | str) -> Behavior:
        r = BehaviorRef.parse(ref)
        return Behavior(
            ref=r, name=f"sound {r.id}", tags=self.tags[r], description="", source="test"
        )

    def get_many(self, refs: Iterable[BehaviorRef | str]) -> list[Behavior]:
        self.calls += 1
        return [self.get(r) for r in refs]

    def load(self, ref: BehaviorRef | str) -> AuditoryData:
        return AuditoryData(np.zeros(800, np.float32), sample_rate=8000)

    def source_version(self, collection: str, modality: Modality | str) -> str | None:
        return None


def test_tfidf_bag_drops_rare_and_universal_tags_and_weights_by_idf() -> None:
    tags = [("a", "all"), ("a", "b", "all"), ("b", "all"), ("c", "all"), ("a", "all")]
    bag, vocab = tfidf_bag(tags)
    assert vocab == ["a", "b"]  # "c" is on one behavior, "all" on every one
    dense = bag.toarray()
    np.testing.assert_allclose(np.linalg.norm(dense[[0, 1, 2, 4]], axis=1), 1.0)
    assert not dense[3].any()
    # "b" (2 of 5) is rarer than "a" (3 of 5): it weighs more in the row holding both
    assert dense[1, 1] > dense[1, 0] > 0


def test_randomized_svd_matches_the_exact_svd() -> None:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((200, 6)) @ rng.standard_normal((6, 40))  # rank 6
    got = randomized_svd_rows(x, 8, rng=np.random.default_rng(1))
    u, s, _ = np.linalg.svd(x, full_matrices=False)
    want = u[:, :6] * s[:6]
    for j in range(6):  # equal up to sign
        assert (
            min(np.abs(got[:, j] - want[:, j]).max(), np.abs(got[:, j] + want[:, j]).max()) < 1e-6
        )
    assert np.abs(got[:, 6:]).max() < 1e-9  # nothing beyond the rank
    again = randomized_svd_rows(x, 8, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(got, again)


def test_tag_embeddings_are_cached_and_deterministic() -> None:
    lib = FakeLibrary(300, seed=0)
    refs, emb = tag_embeddings(lib, "auditory", dim=8)
    assert refs == list(lib.tags) and emb.shape == (300, 8) and emb.dtype == np.float32
    assert tag_embeddings(lib, "auditory", dim=8)[1] is emb and lib.calls == 1
    other = FakeLibrary(300, seed=0)
    np.testing.assert_array_equal(tag_embeddings(other, "auditory", dim=8)[1], emb)
    with pytest.raises(ValueError):
        emb[0, 0] = 1.0  # shared with the cache: read-only


def test_hybrid_features_balance_both_blocks_and_let_a_tag_be_learned() -> None:
    lib = FakeLibrary(600, seed=1)
    refs = list(lib.tags)
    content = np.random.default_rng(2).standard_normal((600, 16)) * 50.0  # big, tag-blind
    both = hybrid_features(refs, content, lib, Modality.AUDITORY, dim=8)
    assert both.shape == (600, 24)
    for block in (both[:, :16], both[:, 16:]):
        assert float(np.mean(np.linalg.norm(block, axis=1))) == pytest.approx(1.0, abs=1e-5)
        np.testing.assert_allclose(block.mean(axis=0), 0.0, atol=1e-5)
    # a direction of the joint space picks out every "bell": the tag is linearly learnable
    bell = lib.kind == WORDS.index("bell")
    w = both[bell].mean(axis=0) - both[~bell].mean(axis=0)
    top = np.argsort(-(both @ w))[: int(bell.sum())]
    assert bell[top].mean() > 0.9
    # the content block alone cannot do that
    c = balanced(content)
    wc = c[bell].mean(axis=0) - c[~bell].mean(axis=0)
    assert bell[np.argsort(-(c @ wc))[:20]].mean() < 0.6
    with pytest.raises(ValidationError, match="not in the library"):
        hybrid_features(
            [BehaviorRef.builtin(Modality.AUDITORY, 9999)], content[:1], lib, Modality.AUDITORY
        )
