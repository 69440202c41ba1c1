"""The study loaders on the real data (skips without ../shared/clea-study)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.learning.study import (
    MISLABELLED_LINES,
    count_exploration_rows,
    filter_sets,
    load_explorations,
    load_final_signals,
    load_queries,
)
from kuri_customizer.names import BUILTIN, Modality, Signal


def test_counts(study_dir: Path) -> None:
    assert count_exploration_rows(study_dir) == 2078
    assert len(load_explorations(study_dir, dedupe=False)) == 2078
    assert len(load_explorations(study_dir, fix_labels=False)) == 608
    # relabelled, three of the five rows repeat correctly labelled sets: 605 distinct
    sets = load_explorations(study_dir)
    assert len(sets) == 605
    assert len({s.user for s in sets}) == 24 and "study:10" not in {s.user for s in sets}
    assert Counter(s.kind for s in sets)["query"] == 383


def test_mislabelled_rows_fixed(study_dir: Path) -> None:
    raw = {s.line: s for s in load_explorations(study_dir, dedupe=False, fix_labels=False)}
    fixed = {s.line: s for s in load_explorations(study_dir, dedupe=False)}
    assert raw[1035].modality is Modality.VISUAL and fixed[1035].modality is Modality.KINETIC
    for line in (1305, 1344, 1542, 2005):
        assert raw[line].modality is Modality.KINETIC
        assert fixed[line].modality is Modality.AUDITORY
    assert set(MISLABELLED_LINES) == {1035, 1305, 1344, 1542, 2005}
    # only those five change
    changed = [ln for ln in raw if raw[ln].modality is not fixed[ln].modality]
    assert sorted(changed) == sorted(MISLABELLED_LINES)
    # the fixed kinetic row holds pid 14's list; refs resolve in the right collection
    assert fixed[1035].user == "study:14" and fixed[1035].signal is Signal.SEARCHING
    assert all(r.collection == BUILTIN for r in fixed[1035].options)
    assert all(r.collection == "study" for r in fixed[1305].options)
    assert (
        max(r.id for s in fixed.values() if s.modality is Modality.AUDITORY for r in s.options)
        <= 866
    )


def test_names_and_collections(study_dir: Path) -> None:
    sets = load_explorations(study_dir, collections={Modality.VISUAL: "icons"})
    assert {s.signal for s in sets} == set(Signal)  # has_information -> has_info
    vis = filter_sets(sets, modality=Modality.VISUAL)
    assert vis and all(r.collection == "icons" for s in vis for r in s.options)
    assert all(s.pid is not None and 2 <= s.pid <= 26 for s in sets)
    searches = filter_sets(sets, kinds=("search",))
    assert all(s.size > 3 or s.kind == "search" for s in searches)


def test_queries_and_finals(study_dir: Path) -> None:
    qs = load_queries(study_dir)
    assert len(qs) == 1035
    assert {q.modality for q in qs} == set(Modality)  # kinesthetic -> kinetic
    assert any(q.choice is None for q in qs) and all(q.choice in (None, 0, 1, 2) for q in qs)
    finals = load_final_signals(study_dir)
    assert len(finals) == 100
    assert any(f.auditory is None for f in finals)  # -2 = left out
    assert all(f.kinetic is None or 0 <= f.kinetic <= 2124 for f in finals)


def test_missing_and_bad_files(tmp_path: Path) -> None:
    with pytest.raises(NotFoundError, match="plays_and_options.csv"):
        load_explorations(tmp_path)
    (tmp_path / "exploration").mkdir()
    (tmp_path / "exploration" / "plays_and_options.csv").write_text(
        'pid,type,signal,explored,ignored\n3,kinetic,idle,"1,x",2\n'
    )
    with pytest.raises(ValidationError, match="line 2: explored"):
        load_explorations(tmp_path)
    (tmp_path / "exploration" / "plays_and_options.csv").write_text("pid,type\n")
    with pytest.raises(ValidationError, match="missing column"):
        load_explorations(tmp_path)
