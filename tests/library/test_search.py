"""Search: ranking, stemming, prefixes, synonyms, filters, listing and limits."""

from __future__ import annotations

import pytest

from kuri_customizer.errors import ValidationError
from kuri_customizer.library import open_library
from kuri_customizer.library.search import match_expressions, synonyms, words


@pytest.fixture(scope="module")
def lib(library_home):
    return open_library(library_home, build=False)


def test_query_parsing() -> None:
    assert words("Look LEFT, now!") == ["look", "left", "now"]
    assert match_expressions("") == [] and match_expressions("  ,; ") == []
    strict, lenient = match_expressions('look "left')
    assert " AND " in strict and " OR " in lenient
    assert "glance" in synonyms("look") and synonyms("zzz") == ("zzz",)


def test_ranked_all_words_first(lib) -> None:
    hits = lib.search("look left", modality="kinetic", limit=100)
    assert len(hits) == 100
    top = hits[:20]
    assert all("left" in b.tags for b in top)
    assert all("look" in b.tags or "glance" in b.tags for b in top)


def test_stemming_prefix_synonyms(lib) -> None:
    searching = lib.search("searching", modality="kinetic", limit=10)
    assert searching and all("search" in b.tags or "scan" in b.tags for b in searching)
    prefix = lib.search("blin", modality="kinetic", limit=10)
    assert prefix and all("blink" in b.tags for b in prefix)
    tired = lib.search("tired", modality="kinetic", limit=10)
    assert tired and all("sad" in b.tags for b in tired)
    nods = lib.search("nodding", modality="kinetic", limit=5)
    assert nods and all("nod" in b.tags for b in nods)


def test_partial_matches_fill_after_full_ones(lib) -> None:
    hits = lib.search("nod zzzunknownword", modality="kinetic", limit=10)
    assert len(hits) == 10 and all("nod" in b.tags for b in hits)
    assert lib.search("zzzunknownword qqqq", modality="kinetic") == []


def test_tag_filters_and(lib) -> None:
    hits = lib.search("", modality="kinetic", tags=("blink", "nod"), limit=100)
    assert len(hits) == 100
    assert all({"blink", "nod"} <= set(b.tags) for b in hits)
    assert lib.count("kinetic") > 0
    both = lib.search("bouncy", modality="kinetic", tags=["nod", "double-blink"], limit=100)
    assert len(both) == 17  # 17 pans x nod x double blink x elastic
    assert lib.search("", tags=("nod", "no-such-tag")) == []
    # tag filters are case-insensitive
    assert lib.search("", modality="kinetic", tags=("NOD",), limit=5) == lib.search(
        "", modality="kinetic", tags=("nod",), limit=5
    )


def test_empty_query_lists_in_id_order(lib) -> None:
    hits = lib.search("", modality="kinetic", limit=100)
    assert [b.ref.id for b in hits] == list(range(100))
    assert all(b.modality.value == "kinetic" for b in hits)


def test_modality_and_collection_filters(lib) -> None:
    assert all(b.modality.value == "kinetic" for b in lib.search("left", modality="kinetic"))
    assert lib.search("left", collection="nosuch") == []
    assert lib.search("left", collection="builtin", modality="kinetic", limit=3)


def test_limits(lib) -> None:
    assert len(lib.search("head", limit=1)) == 1
    for bad in (0, 101, -3):
        with pytest.raises(ValidationError, match="limit"):
            lib.search("head", limit=bad)


def test_odd_input_is_safe(lib) -> None:
    for q in [
        '"',
        "AND",
        "OR NOT",
        "*",
        "NEAR(",
        "left)",
        "'; DROP TABLE lib_behaviors; --",
        "ünïcödé",
    ]:
        lib.search(q, limit=5)
    assert lib.count("kinetic") == 2125


def test_search_is_deterministic(lib) -> None:
    a = [b.ref for b in lib.search("look", limit=50)]
    b = [b.ref for b in lib.search("look", limit=50)]
    assert a == b
