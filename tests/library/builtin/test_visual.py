"""The built-in visual library: counts, determinism, rendering options, tags, near-duplicates."""

from __future__ import annotations

import collections
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kuri_customizer.errors import KuriError
from kuri_customizer.library.builtin.base import BuiltinEntry
from kuri_customizer.library.builtin.visual import (
    N_BEHAVIORS,
    TEMPOS,
    VisualSource,
    _allocate,
    frame_count,
    poster_index,
    render_frames,
)
from kuri_customizer.library.builtin.visual_motion import MOTION_NAMES
from kuri_customizer.library.builtin.visual_quality import (
    hash_recipes,
    near_duplicate_pairs,
    near_duplicates,
)
from kuri_customizer.library.records import VisualData


@pytest.fixture(scope="module")
def source() -> VisualSource:
    return VisualSource()


@pytest.fixture(scope="module")
def entries(source: VisualSource) -> list[BuiltinEntry]:
    return source.entries()


def test_count_and_ids(entries: list[BuiltinEntry]) -> None:
    assert len(entries) == N_BEHAVIORS >= 5912
    assert [e.id for e in entries] == list(range(len(entries)))
    assert all(isinstance(e, BuiltinEntry) for e in entries)


def test_entries_identical_across_constructions(entries: list[BuiltinEntry]) -> None:
    again = VisualSource().entries()
    assert again == entries
    assert [e.recipe for e in again] == [e.recipe for e in entries]


def test_recipes_are_json_and_names_nonempty(entries: list[BuiltinEntry]) -> None:
    for e in entries[::37]:
        assert json.loads(json.dumps(e.recipe)) == e.recipe
        assert e.name and e.description.endswith(".")
        assert all(t == t.lower() and t for t in e.tags)
        assert 0.9 <= e.duration_s <= 2.5


def test_same_recipe_same_bytes(entries: list[BuiltinEntry]) -> None:
    for e in (entries[5], entries[2500], entries[-1]):
        a = VisualSource().load(e.recipe, size=64)
        b = VisualSource().load(dict(e.recipe), size=64)
        assert a.frames.tobytes() == b.frames.tobytes()
        assert a.fps == b.fps


def test_frame_shapes_dtype_fps(source: VisualSource, entries: list[BuiltinEntry]) -> None:
    seen = set()
    for e in entries:
        if e.recipe["motion"] in seen:
            continue
        seen.add(e.recipe["motion"])
        data = source.load(e.recipe)
        assert isinstance(data, VisualData)
        assert data.frames.dtype == np.uint8
        t, h, w, c = data.frames.shape
        assert (h, w, c) == (128, 128, 3) and t >= 12
        assert 15 <= data.fps <= 30
        assert data.duration_s == pytest.approx(e.duration_s)
        # Something moves or changes over the loop, and the icon is visible.
        assert np.abs(data.frames.astype(int) - data.frames[:1]).max() > 20, e.recipe["motion"]
        poster = data.frames[poster_index(e.recipe)].astype(int)
        assert poster.std() > 10
    assert seen == set(MOTION_NAMES)


def test_size_option(source: VisualSource, entries: list[BuiltinEntry]) -> None:
    for size in (32, 64, 200):
        assert source.load(entries[10].recipe, size=size, n_frames=2).frames.shape[1:] == (
            size,
            size,
            3,
        )
    for bad in (8, 5000, 64.0):
        with pytest.raises(KuriError, match="size"):
            source.load(entries[10].recipe, size=bad)  # type: ignore[arg-type]


def test_n_frames_subsamples_evenly(source: VisualSource, entries: list[BuiltinEntry]) -> None:
    e = entries[1234]
    full = source.load(e.recipe, size=48)
    total = frame_count(e.recipe)
    sub = source.load(e.recipe, size=48, n_frames=4)
    assert sub.frames.shape == (4, 48, 48, 3)
    idx = (np.arange(4) * total) // 4
    assert np.array_equal(sub.frames, full.frames[idx])
    assert sub.duration_s == pytest.approx(full.duration_s)
    assert source.load(e.recipe, size=48, n_frames=total).frames.shape[0] == total
    for bad in (0, total + 1, 2.5):
        with pytest.raises(KuriError, match="n_frames"):
            source.load(e.recipe, n_frames=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"motion": "moonwalk"}, "motion"),
        ({"palette": "plaid"}, "palette"),
        ({"background": "wallpaper"}, "background"),
        ({"tempo": "presto"}, "tempo"),
        ({"glyph": "zz"}, "glyph"),
        ({"style": "brands"}, "style"),
    ],
)
def test_bad_recipe_names_the_field(entries: list[BuiltinEntry], change: dict, field: str) -> None:
    with pytest.raises(KuriError, match=field):
        VisualSource().load({**entries[0].recipe, **change}, size=32)


def test_missing_field(entries: list[BuiltinEntry]) -> None:
    recipe = dict(entries[0].recipe)
    del recipe["motion"]
    with pytest.raises(KuriError, match="'motion' missing"):
        VisualSource().load(recipe)


def test_variety(entries: list[BuiltinEntry]) -> None:
    pictos = {(e.recipe["pictogram"], e.recipe["style"]) for e in entries}
    assert len(pictos) >= 500
    assert len({e.recipe["pictogram"] for e in entries}) >= 500
    assert {e.recipe["motion"] for e in entries} == set(MOTION_NAMES)
    assert {e.recipe["tempo"] for e in entries} == set(TEMPOS)
    # The same pictogram never repeats a motion.
    per = collections.Counter(
        (e.recipe["pictogram"], e.recipe["style"], e.recipe["motion"]) for e in entries
    )
    assert max(per.values()) == 1


def test_top_words_have_twenty_behaviors(source: VisualSource, entries: list[BuiltinEntry]) -> None:
    words = source.top_words()
    assert len(words) == 40 == len(set(words))
    counts = collections.Counter(t for e in entries for t in set(e.tags))
    short = {w: counts[w] for w in words if counts[w] < 20}
    assert not short
    for w in (
        "search",
        "find",
        "map",
        "box",
        "item",
        "info",
        "idea",
        "wait",
        "sleep",
        "happy",
        "alert",
    ):
        assert counts[w] >= 20, w


def test_tags_hold_fontawesome_terms_and_recipe_words(entries: list[BuiltinEntry]) -> None:
    magnifier = [e for e in entries if e.recipe["pictogram"] == "magnifying-glass"]
    assert len(magnifier) >= 5
    for e in magnifier:
        assert {"search", "find", "searching", "magnifying", "glass"} <= set(e.tags)
        assert e.recipe["motion"] in e.tags or any(w in e.tags for w in e.name.lower().split())
        assert e.recipe["tempo"] in e.tags or "steady" in e.tags


def test_signal_icons_prefer_fitting_motions(entries: list[BuiltinEntry]) -> None:
    radar_like = {
        "radar",
        "orbit",
        "scan",
        "ripple",
        "spin",
        "slide",
        "peek",
        "shake",
        "rock",
        "zoom",
        "spinner",
        "dash",
    }
    search = [
        e
        for e in entries
        if e.recipe["pictogram"] == "magnifying-glass" and e.recipe["style"] == "solid"
    ]
    assert sum(e.recipe["motion"] in radar_like for e in search) >= len(search) // 2


def test_near_duplicate_definition() -> None:
    base = np.array(
        [[0, 0, 0], [0b1111, 0, 0], [0b11111, 0, 0], [2**64 - 1, 5, 5]], dtype=np.uint64
    )
    flags = near_duplicates(base)
    # rows 0,1,2 are within 4 bits of one another on every frame; row 3 is far.
    assert flags.tolist() == [True, True, True, False]
    assert near_duplicates(base, max_bits=3).tolist() == [False, True, True, False]
    assert (0, 1) in near_duplicate_pairs(base, [0, 1, 2, 3])


def test_near_duplicate_rate_on_a_sample(entries: list[BuiltinEntry]) -> None:
    rng = np.random.default_rng(3)
    ids = np.sort(rng.choice(len(entries), 160, replace=False))
    hashes = hash_recipes([entries[i].recipe for i in ids], size=128)
    assert hashes.shape == (160, 3)
    assert near_duplicates(hashes).mean() <= 0.01


def test_identical_animation_is_flagged(entries: list[BuiltinEntry]) -> None:
    r = entries[77].recipe
    other = {**r, "palette": "mono" if r["palette"] != "mono" else "sky"}
    hashes = hash_recipes([r, other, entries[3000].recipe])
    # A palette swap alone is a near-duplicate (the hash sees shape, not colour).
    assert near_duplicates(hashes)[:2].all()


def test_render_frames_matches_load(entries: list[BuiltinEntry]) -> None:
    r = entries[4321].recipe
    full = VisualSource().load(r, size=40).frames
    total = frame_count(r)
    picked = render_frames(r, [0, total // 2, total - 1], size=40)
    assert np.array_equal(picked, full[[0, total // 2, total - 1]])


def test_representative_frame(source: VisualSource, entries: list[BuiltinEntry]) -> None:
    e = entries[999]
    frame = source.representative_frame(e.recipe)
    assert frame.shape == (96, 96, 3) and frame.dtype == np.uint8
    full = source.load(e.recipe, size=96).frames
    assert np.array_equal(frame, full[poster_index(e.recipe)])
    with pytest.raises(KuriError, match="motion"):
        source.representative_frame({**e.recipe, "motion": "nope"})


def test_smaller_library_option() -> None:
    small = VisualSource(n_behaviors=1500)
    assert len(small.entries()) == 1500
    assert small.version != VisualSource.version
    with pytest.raises(KuriError, match="n_behaviors"):
        VisualSource(n_behaviors=0)


@settings(max_examples=50, deadline=None)
@given(
    weights=st.lists(st.floats(0.5, 10.0), min_size=1, max_size=60),
    extra=st.integers(0, 500),
)
def test_allocation_sums_and_gives_everyone_one(weights: list[float], extra: int) -> None:
    total = len(weights) + extra
    counts = _allocate(weights, total)
    assert sum(counts) == total
    assert min(counts) >= 1
    # Heavier items never get fewer behaviors than lighter ones (up to one for rounding).
    order = np.argsort(weights, kind="stable")
    assert all(
        counts[order[i]] <= counts[order[j]] + 1
        for i in range(len(order))
        for j in range(i, len(order))
    )
