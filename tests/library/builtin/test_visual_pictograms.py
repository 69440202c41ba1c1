"""The frozen Font Awesome pictogram table and the curated vocabulary."""

from __future__ import annotations

import json

import pytest

from kuri_customizer.errors import KuriError
from kuri_customizer.library.builtin.visual import OVERRIDES_FILE, VisualSource
from kuri_customizer.library.builtin.visual_pictograms import (
    build_table,
    font_path,
    fontawesome_dir,
    glyph_available,
    load_table,
    read_vocabulary,
)
from kuri_customizer.resources import behaviors_dir


def test_table_loads_and_is_unique() -> None:
    table = load_table()
    assert len(table) >= 1000
    assert len({p.key for p in table}) == len(table)
    assert {p.style for p in table} == {"solid", "regular"}
    assert all(p.terms and p.label for p in table)


def test_vocabulary_icons_are_in_the_table() -> None:
    vocab = read_vocabulary()
    names = {p.name for p in load_table()}
    excluded = set(vocab["exclude"])
    for group in vocab["groups"]:
        assert group["signal"] in {"idle", "searching", "has_item", "has_info"}
        for icon in group["icons"]:
            assert icon in names or icon in excluded, icon
    assert not names & excluded


def test_table_matches_installed_fontawesome() -> None:
    meta = json.loads((fontawesome_dir() / "metadata" / "icons.json").read_text(encoding="utf-8"))
    frozen = {(p.name, p.style): p for p in load_table()}
    rebuilt = build_table()
    for row in rebuilt:
        p = frozen.get((row["name"], row["style"]))
        if p is not None:
            assert int(row["unicode"], 16) == p.codepoint
    for p in list(frozen.values())[::50]:
        assert meta[p.name]["unicode"] == f"{p.codepoint:x}"


def test_every_glyph_renders() -> None:
    for p in load_table():
        assert glyph_available(p.style, p.codepoint), p.key


def test_font_paths() -> None:
    assert font_path("solid").suffix == ".ttf"
    with pytest.raises(KuriError, match="style"):
        font_path("brands")


def test_overrides_match_the_library_version() -> None:
    path = behaviors_dir() / OVERRIDES_FILE
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["version"] == VisualSource.version
    entries = VisualSource().entries()
    generated = VisualSource().generated_recipes()
    for k, change in list(data["overrides"].items())[:20]:
        assert {**generated[int(k)], **change} == entries[int(k)].recipe


def test_bad_vocabulary_file(tmp_path) -> None:
    bad = tmp_path / "v.json"
    bad.write_text('{"groups": []}', encoding="utf-8")
    with pytest.raises(KuriError, match="top_words"):
        read_vocabulary(bad)
    bad.write_text("{oops", encoding="utf-8")
    with pytest.raises(KuriError, match="invalid JSON"):
        read_vocabulary(bad)
