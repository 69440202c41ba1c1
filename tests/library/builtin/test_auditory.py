"""The built-in auditory library: counts, determinism, normalization, fades, tags, near-duplicates."""

from __future__ import annotations

import collections
import json

import numpy as np
import pytest

from kuri_customizer.errors import KuriError
from kuri_customizer.library.builtin.auditory import MAX_S, MIN_S, AuditorySource
from kuri_customizer.library.builtin.auditory_dsp import (
    SAMPLE_RATE,
    TARGET_LUFS,
    end_click,
    loudness_lufs,
    mfcc_stats,
)
from kuri_customizer.library.builtin.auditory_kinds import KINDS
from kuri_customizer.library.builtin.auditory_quality import near_duplicates
from kuri_customizer.library.builtin.base import BuiltinEntry
from kuri_customizer.library.records import AuditoryData


@pytest.fixture(scope="module")
def source() -> AuditorySource:
    return AuditorySource()


@pytest.fixture(scope="module")
def entries(source: AuditorySource) -> list[BuiltinEntry]:
    return source.entries()


@pytest.fixture(scope="module")
def sample(
    source: AuditorySource, entries: list[BuiltinEntry]
) -> list[tuple[BuiltinEntry, AuditoryData]]:
    """Every 7th sound: covers every kind, pitch, tempo and timbre."""
    return [(e, source.load(e.recipe)) for e in entries[::7]]


def test_count_and_ids(entries: list[BuiltinEntry]) -> None:
    assert 900 <= len(entries) <= 1000 and len(entries) >= 867
    assert [e.id for e in entries] == list(range(len(entries)))
    assert {e.recipe["kind"] for e in entries} == set(KINDS)


def test_entries_identical_across_constructions(entries: list[BuiltinEntry]) -> None:
    assert AuditorySource().entries() == entries
    for e in entries[::50]:
        assert json.loads(json.dumps(e.recipe)) == e.recipe


def test_same_recipe_same_bytes(entries: list[BuiltinEntry]) -> None:
    for e in (entries[0], entries[400], entries[-1]):
        a = AuditorySource().load(e.recipe).waveform
        b = AuditorySource().load(json.loads(json.dumps(e.recipe))).waveform
        assert a.tobytes() == b.tobytes()


def test_format_and_duration(sample: list[tuple[BuiltinEntry, AuditoryData]]) -> None:
    kinds = set()
    for e, d in sample:
        kinds.add(e.recipe["kind"])
        assert d.sample_rate == SAMPLE_RATE == 22050
        assert d.waveform.dtype == np.float32 and d.waveform.ndim == 1
        assert MIN_S <= d.duration_s <= MAX_S
        assert d.duration_s == pytest.approx(e.duration_s, abs=1e-3)
        assert np.isfinite(d.waveform).all()
    assert kinds == set(KINDS)


def test_normalized_and_not_clipped(sample: list[tuple[BuiltinEntry, AuditoryData]]) -> None:
    levels = []
    for _, d in sample:
        assert float(np.max(np.abs(d.waveform))) <= 0.99
        levels.append(loudness_lufs(d.waveform, SAMPLE_RATE))
    lufs = np.array(levels)
    assert np.all(np.abs(lufs - TARGET_LUFS) < 1.0), lufs.min()


def test_no_clicks_at_the_ends(sample: list[tuple[BuiltinEntry, AuditoryData]]) -> None:
    for e, d in sample:
        assert d.waveform[0] == 0.0 and abs(float(d.waveform[-1])) < 1e-6, e.name
        assert not end_click(d.waveform, SAMPLE_RATE), e.name


def test_tags_cover_pitch_tempo_mood_kind(entries: list[BuiltinEntry]) -> None:
    counts = collections.Counter(t for e in entries for t in set(e.tags))
    for word in ("high", "low", "slow", "fast", "happy", "calm", "urgent", "sad", "curious"):
        assert counts[word] >= 20, word
    for word in (
        "beep",
        "chirp",
        "arpeggio",
        "major",
        "minor",
        "motif",
        "purr",
        "whistle",
        "alarm",
        "buzz",
        "babble",
    ):
        assert counts[word] >= 20, word
    for e in entries[::97]:
        assert e.recipe["pitch"] in e.tags and e.recipe["timbre"] in e.tags
        assert e.recipe["pitch"] in e.description and e.recipe["tempo"] in e.description


def test_near_duplicate_rate_on_a_sample(sample: list[tuple[BuiltinEntry, AuditoryData]]) -> None:
    stats = np.array([mfcc_stats(d.waveform, SAMPLE_RATE) for _, d in sample])
    assert stats.shape == (len(sample), 48)
    assert near_duplicates(stats).mean() <= 0.01
    # A copy is a near-duplicate.
    twin = np.vstack([stats, stats[:1]])
    flags = near_duplicates(twin)
    assert flags[0] and flags[-1]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"timbre": "kazoo"}, "timbre"),
        ({"duration": 9.0}, "duration"),
        ({"events": []}, "events"),
        ({"duration": "x"}, "duration"),
    ],
)
def test_bad_recipe_names_the_field(entries: list[BuiltinEntry], change: dict, field: str) -> None:
    with pytest.raises(KuriError, match=field):
        AuditorySource().load({**entries[0].recipe, **change})


def test_missing_field(entries: list[BuiltinEntry]) -> None:
    recipe = dict(entries[0].recipe)
    del recipe["seed"]
    with pytest.raises(KuriError, match="'seed' missing"):
        AuditorySource().load(recipe)
    bad_event = {**entries[0].recipe, "events": [{"t": 0.0, "d": 0.3}]}
    with pytest.raises(KuriError, match="f0"):
        AuditorySource().load(bad_event)
