"""Find-rank of study 2's ranking participants (``evaluation/find_ranking.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.evaluation.find import FindSettings
from kuri_customizer.evaluation.find_data import study_find_data
from kuri_customizer.evaluation.find_ranking import PAIR_COUNTS, ranking_cases, run_ranking_find
from kuri_customizer.names import Modality


@pytest.fixture(scope="module")
def kinetic_data(kinetic_home: Path, study_dir: Path):
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    table = library_inputs(kinetic_home, lib, Modality.KINETIC)
    return lib, study_find_data(lib, table, study_dir, Modality.KINETIC)


def test_rankers_training_pairs_never_hold_the_favorite(kinetic_data, study_dir: Path) -> None:
    _, data = kinetic_data
    cases, notes = ranking_cases(study_dir, Modality.KINETIC, known=set(data.refs))
    assert len(cases) == 14 and not notes  # 14 kinetic participants (the pilot left out)
    for c in cases:
        assert c.pairs and all(c.favorite not in p for p in c.pairs)
        assert len(c.pairs) + c.n_removed == 100 and len(c.pairs) >= max(PAIR_COUNTS)
        assert all(a != b for a, b in c.pairs)
    assert {c.condition for c in cases} - {"unknown"}  # read from the non-super trials
    again, _ = ranking_cases(study_dir, Modality.KINETIC, known=set(data.refs))
    assert [c.pairs for c in again] == [c.pairs for c in cases]  # seeded


def test_rankers_are_replayed_through_the_suggester(kinetic_data, study_dir: Path) -> None:
    from kuri_customizer.learning.features.tagfeatures import tag_embeddings

    lib, data = kinetic_data
    cases, _ = ranking_cases(study_dir, Modality.KINETIC, known=set(data.refs))
    tag_refs, tag = tag_embeddings(lib, Modality.KINETIC)
    row = {r: i for i, r in enumerate(tag_refs)}
    feats = {None: np.asarray(tag, dtype=np.float64)[[row[r] for r in data.refs]]}
    s = FindSettings(methods=("id", "random", "tags"), n_particles=64)
    res = run_ranking_find(data, cases[:2], s, feats_of={"tags": feats}, prior=None)
    n = len(data.refs)
    assert {r["k"] for r in res.rows} == {str(k) for k in PAIR_COUNTS}
    assert all(1.0 <= r["rank"] <= n for r in res.rows)
    by = {(r["method"], r["user"], r["k"]): r for r in res.rows}
    for c in cases[:2]:
        assert by[("id", c.user, "0")]["rank"] == data.refs.index(c.favorite) + 1
        assert by[("tags", c.user, "0")]["basis"] == "population"  # study 1's finals
        assert by[("tags", c.user, "10")]["basis"] == "posterior"


def test_ranking_report_splits_by_the_favorites_condition(
    kinetic_data, study_dir: Path, tmp_path: Path
) -> None:
    from kuri_customizer.evaluation.find_report import markdown, write_find_report

    _, data = kinetic_data
    cases, _ = ranking_cases(study_dir, Modality.KINETIC, known=set(data.refs))
    s = FindSettings(methods=("id", "random"), n_particles=64)
    res = run_ranking_find(data, cases, s, feats_of={}, prior=None)
    assert res.population == "ranking" and len({r["user"] for r in res.rows}) == 14
    lines = markdown([res]).splitlines()
    at = next(
        i for i, line in enumerate(lines) if line.startswith("### By the favorite's condition")
    )
    header = lines[at + 2]
    for c in {c.condition for c in cases}:
        assert f"{c} (n {sum(x.condition == c for x in cases)})" in header
    write_find_report([res], tmp_path)
    rows = (tmp_path / "find_rows.csv").read_text().splitlines()
    assert rows[0].endswith(",condition") and len(rows) == len(res.rows) + 1
