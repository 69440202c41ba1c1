"""Find-rank (``evaluate --task find``): ranks, folds, leakage and the imported-collection path."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.evaluation.find import (
    FeatureCache,
    FindSettings,
    evidence_draws,
    fold_training_sets,
    log_pieces,
    method_features,
    mid_rank,
    run_find,
)
from kuri_customizer.evaluation.find_data import (
    FindData,
    _pieces_for,
    assign_folds,
    study_find_data,
)
from kuri_customizer.names import BehaviorRef, Modality, Signal


def _k(i: int) -> BehaviorRef:
    return BehaviorRef("builtin", Modality.KINETIC, i)


def test_ties_get_mid_ranks_and_disallowed_items_go_last() -> None:
    flat = np.zeros(9)
    allowed = np.ones(9, dtype=bool)
    assert mid_rank(flat, allowed, 0) == 5.0  # everything equal → the middle, not id order
    assert mid_rank(flat, allowed, 8) == 5.0
    s = np.array([3.0, 2.0, 2.0, 2.0, 1.0])
    assert mid_rank(s, np.ones(5, bool), 0) == 1.0
    assert mid_rank(s, np.ones(5, bool), 2) == 3.0  # ranks 2, 3, 4 share 3
    assert mid_rank(s, np.ones(5, bool), 4) == 5.0
    blocked = np.array([False, True, True, True, True])
    assert mid_rank(s, blocked, 4) == 4.0  # the blocked best item no longer counts above it
    assert mid_rank(s, blocked, 0) == 5.0  # and comes after every allowed item


def test_evidence_pieces_never_hold_the_final() -> None:
    f = _k(7)
    lists = [((_k(1), _k(2)), (_k(3), f)), ((_k(4),), (_k(5), _k(6))), ((f,), (_k(8),))]
    answers = [((_k(1), f, _k(2)), f), ((_k(3), _k(4), _k(5)), None)]
    known = {_k(i) for i in range(10)}
    pieces, shown = _pieces_for(f, lists, answers, known)
    assert shown
    assert [p.kind for p in pieces] == ["try", "answer"]
    assert all(f not in p.options for p in pieces)
    _, shown2 = _pieces_for(_k(9), lists[1:2], answers[1:], known)
    assert not shown2


def test_folds_are_grouped_and_seeded() -> None:
    people = [f"study:{i}" for i in range(2, 27)]
    folds = assign_folds(people, 6, seed=0)
    assert folds == assign_folds(list(reversed(people)), 6, seed=0)
    sizes = np.bincount(list(folds.values()))
    assert len(sizes) == 6 and sizes.min() >= 4 and sizes.max() <= 5
    assert folds != assign_folds(people, 6, seed=1)


@pytest.fixture(scope="module")
def kinetic_data(kinetic_home: Path, study_dir: Path):
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    table = library_inputs(kinetic_home, lib, Modality.KINETIC)
    return lib, study_find_data(lib, table, study_dir, Modality.KINETIC)


def test_study_cases_and_no_held_out_designer_in_training(kinetic_data) -> None:
    _, data = kinetic_data
    assert len(data.cases) == 96  # 100 designer × signal rows, 4 with kinetic left out (-2)
    assert {c.user for c in data.cases} >= {"study:10"}  # finals but no exploration rows
    # pid 10: no exploration rows, but queries.csv holds their answers: evidence = answers only
    assert all(p.kind == "answer" for c in data.cases if c.user == "study:10" for p in c.pieces)
    for fold in set(data.folds.values()):
        held = {u for u, f in data.folds.items() if f == fold}
        train = fold_training_sets(data, fold)
        assert train and not ({s.user for s in train} & held)
        assert len(train) + sum(s.user in held for s in data.sets) == len(data.sets)


def test_find_rank_never_sees_a_set_or_query_holding_the_final(kinetic_data, tmp_path) -> None:
    from kuri_customizer.store import Store

    _, data = kinetic_data
    store = Store.open(tmp_path)
    n_logged = 0
    for c in data.cases:
        for k, d, pieces in evidence_draws(c, (0, 1, 3, 10, "all"), 3, seed=0):
            assert all(c.target not in p.options for p in pieces)
            name = f"{c.user}:{c.signal.value}:{k}:{d}"
            log_pieces(store, name, c.signal, c.modality, pieces)
            for ps in store.presented_sets(user=name):
                assert c.target not in ps.explored and c.target not in ps.ignored
                n_logged += 1
            for qa in store.query_answers(user=name):
                assert c.target not in qa.options
    assert n_logged > 50
    store.close()


def test_run_find_ranks_through_the_suggester_and_trains_without_the_fold(kinetic_data) -> None:
    lib, data = kinetic_data
    s = FindSettings(methods=("id", "random", "tags", "nce"), ks=(0, 1), draws=1, epochs=1,
                     patience=1, n_particles=64, max_cases=10)  # fmt: skip
    res = run_find(data, s, lib=lib)
    n = len(data.refs)
    assert res.rows and all(1.0 <= r["rank"] <= n for r in res.rows)
    by = {(r["method"], r["user"], r["signal"], r["k"]): r for r in res.rows}
    for c in data.cases[:10]:
        assert by[("id", c.user, c.signal.value, "0")]["rank"] == c.target.id + 1
        # k = 0: the population's finals, never id order or all-equal scores
        assert by[("tags", c.user, c.signal.value, "0")]["basis"] == "population"
    for t in res.training:
        held = {u for u, f in data.folds.items() if f == t["fold"]}
        assert t["method"] == "nce" and not (set(t["train_people"]) & held)


def test_text_variants_join_balanced_blocks(kinetic_home: Path) -> None:
    """``tags+text`` = [tags | text], each block centred and scaled to mean row norm 1 (so
    each counts alike in the suggester's cosines); the text embedding is stubbed."""
    from kuri_customizer.learning.features.tagfeatures import balanced
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    try:
        refs = list(lib.refs(Modality.KINETIC))
        data = FindData("study", Modality.KINETIC, refs, np.zeros((len(refs), 1)), [], {}, [], {})
        s = FindSettings()
        memo = {"text": np.random.default_rng(0).standard_normal((len(refs), 384)) + 3.0}
        joined, tags, text, fresh = (
            method_features(data, m, None, s, lib=lib, cache=FeatureCache(None), memo=memo)[0][None]
            for m in ("tags+text", "tags", "text", "fresh+text")
        )
    finally:
        lib.close()
    d = tags.shape[1]
    assert joined.shape == (len(refs), d + s.text_dim)
    for block in (joined[:, :d], joined[:, d:]):
        assert np.allclose(block.mean(axis=0), 0.0, atol=1e-9)
        assert np.mean(np.linalg.norm(block, axis=1)) == pytest.approx(1.0)
    assert np.allclose(joined[:, d:], balanced(text)) and np.allclose(joined[:, :d], balanced(tags))
    assert np.array_equal(fresh, joined)  # fresh+text: the same features, replayed as fresh


def test_quick_cli_writes_the_tables(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.cli import main

    out = tmp_path / "find"
    assert main(["evaluate", "--task", "find", "--quick", "--population", "simulated",
                 "--data-dir", str(kinetic_home), "--out", str(out), "--methods",
                 "id,random,tags,default"]) == 0  # fmt: skip
    report = (out / "find_report.md").read_text()
    assert "simulated / kinetic" in report and "| tags |" in report and "k = 0" in report
    rows = (out / "find_summary.csv").read_text().splitlines()
    assert rows[0].startswith("population,modality,method,k,subset")
    assert any(r.startswith("simulated,kinetic,oracle,0,all") for r in rows)


def test_bad_task_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kuri_customizer.cli import main

    assert main(["evaluate", "--task", "nope", "--out", str(tmp_path)]) == 2
    assert "--task" in capsys.readouterr().err


def _write_wav(path: Path, freq: float) -> None:
    t = np.arange(8000) / 16000.0
    y = (0.3 * np.sin(2 * np.pi * freq * t) * 32767).astype(np.int16)
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(y.tobytes())


def test_imported_study_collection_path(
    kinetic_home: Path, study_dir: Path, tmp_path: Path
) -> None:
    """Visual / auditory find-rank runs on a collection imported under the study's ids; here
    a small auditory collection of our own sounds numbered as the designers' finals."""
    import shutil

    from kuri_customizer.evaluation.find_task import run_find_task
    from kuri_customizer.learning.study import load_final_signals
    from kuri_customizer.library import open_library
    from kuri_customizer.library.importers import import_collection

    home = tmp_path / "home"
    shutil.copytree(kinetic_home, home)
    s = FindSettings(methods=("id", "tags"), ks=(0,), draws=1, n_particles=64)
    # absent: skipped with the reason
    res, skipped = run_find_task(s, data_dir=home, study_dir=study_dir, populations=("study",),
                                 modalities=(Modality.AUDITORY,))  # fmt: skip
    assert not res and "import" in skipped[0] and "study" in skipped[0]
    ids = sorted({f.auditory for f in load_final_signals(study_dir) if f.auditory is not None})
    folder = tmp_path / "sounds"
    folder.mkdir()
    lines = [",fname"]
    for n, i in enumerate(ids[:30]):
        _write_wav(folder / f"s{i}.wav", 200.0 + 40 * n)
        lines.append(f"{i},s{i}.wav")
    (tmp_path / "ids.csv").write_text("\n".join(lines) + "\n")
    lib = open_library(home, build=False, progress=False)
    import_collection(lib, folder, modality="auditory", collection="study",
                      ids_csv=tmp_path / "ids.csv", in_process=True)  # fmt: skip
    lib.close()
    res, skipped = run_find_task(s, data_dir=home, study_dir=study_dir, populations=("study",),
                                 modalities=(Modality.AUDITORY,))  # fmt: skip
    # study 1's part runs; study 2's auditory rankers need items we did not import: skipped, why
    assert len(res) == 1 and res[0].population == "study" and res[0].modality is Modality.AUDITORY
    assert len(skipped) == 1 and skipped[0].startswith("ranking/auditory: none of the 14 study-2")
    assert res[0].rows and all(1.0 <= r["rank"] <= 30 for r in res[0].rows)
    assert {r["user"] for r in res[0].rows} <= {f"study:{i}" for i in range(2, 27)}


def test_listwise_loss_prefers_the_explored_item() -> None:
    import torch

    from kuri_customizer.learning.features.losses import listwise_nce_loss

    good = torch.tensor([[5.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    loss = listwise_nce_loss(good)
    assert loss.shape == (2,) and loss[0] < loss[1]
    assert torch.isclose(loss[1], torch.log(torch.tensor(3.0)))
    pad = listwise_nce_loss(torch.tensor([[0.0, 0.0, 9.0]]), torch.tensor([[True, True, False]]))
    assert torch.isclose(pad[0], torch.log(torch.tensor(2.0)))


def test_listwise_training_learns_a_signal_direction(kinetic_home: Path) -> None:
    """Lists where one person tries the items with the largest first input value for idle:
    the listwise model's held-out list AUC rises well above the untrained encoder's."""
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.learning.features.listwise import ListwiseConfig, train_listwise
    from kuri_customizer.learning.study import ExplorationSet
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    table = library_inputs(kinetic_home, lib, Modality.KINETIC)
    refs = list(table.refs)[:400]
    x = np.asarray(table.x[:400], dtype=np.float32)
    key = x[:, 10:40, 0].mean(axis=1)  # mean pan in the first half: what "idle" tries follow
    rng = np.random.default_rng(0)
    sets = []
    for u in range(8):
        for _ in range(6):
            shown = rng.choice(400, 20, replace=False)
            top = shown[np.argsort(-key[shown])[:3]]
            rest = [i for i in shown if i not in top]
            sets.append(ExplorationSet(f"u{u}", Signal.IDLE, Modality.KINETIC,
                                     tuple(refs[i] for i in top), tuple(refs[i] for i in rest)))  # fmt: skip
    out = train_listwise(ListwiseConfig(Modality.KINETIC, dim=8, epochs=25, patience=0), x, refs,
                         sets)  # fmt: skip
    assert out.features[None].shape == (400, 8)
    assert out.info["val_auc"] > max(0.75, out.info["initial_val_auc"] + 0.1)
    again = train_listwise(
        ListwiseConfig(Modality.KINETIC, dim=8, epochs=2, patience=0), x, refs, sets
    )
    again2 = train_listwise(
        ListwiseConfig(Modality.KINETIC, dim=8, epochs=2, patience=0), x, refs, sets
    )
    assert np.array_equal(again.features[None], again2.features[None])  # seeded


def test_every_candidate_is_tested_against_default_tags_and_text() -> None:
    """find_tests.csv holds each candidate variant vs ``default``, ``tags`` and ``text``
    (not only the best method at k = 0), from per-person mean ranks."""
    from kuri_customizer.evaluation.find import FindResult
    from kuri_customizer.evaluation.find_report import tests

    rng = np.random.default_rng(0)
    shift = {"id": 900, "random": 800, "tags": 300, "text": 310, "default": 320,
             "tags+text": 200, "ae+text": 400}  # fmt: skip
    rows = [
        {"method": m, "user": f"p{u}", "signal": "idle", "k": k, "rank": float(base + rng.integers(50)),
         "shown": True, "basis": "population", "n_items": 1000, "draw": 0}
        for m, base in shift.items() for u in range(8) for k in ("0", "all")
    ]  # fmt: skip
    out = tests(FindResult("study", Modality.KINETIC, FindSettings(), rows=rows))
    pairs = {(t["k"], t["a"], t["b"]) for t in out}
    assert ("0", "tags+text", "default") in pairs  # the best at k = 0 vs the references
    for k in ("0", "all"):
        assert {(k, "ae+text", b) for b in ("default", "tags", "text")} <= pairs
    t = next(t for t in out if (t["k"], t["a"], t["b"]) == ("0", "ae+text", "default"))
    assert t["n_people"] == 8 and t["b_better"] == 8 and t["p"] < 0.05


def test_fresh_text_is_tested_against_id_random_and_fresh() -> None:
    """``fresh+text`` (the app's kinetic features as a fresh install): find_tests.csv holds it
    against id, random and ``fresh`` at every k (the switch's decision rule)."""
    from kuri_customizer.evaluation.find import FindResult
    from kuri_customizer.evaluation.find_report import tests

    rng = np.random.default_rng(1)
    shift = {"id": 900, "random": 800, "tags": 300, "text": 310, "default": 320, "fresh": 500,
             "tags+text": 200, "fresh+text": 450}  # fmt: skip
    rows = [
        {"method": m, "user": f"p{u}", "signal": "idle", "k": k, "rank": float(base + rng.integers(30)),
         "shown": True, "basis": "population", "n_items": 1000, "draw": 0}
        for m, base in shift.items() for u in range(8) for k in ("0", "all")
    ]  # fmt: skip
    out = tests(FindResult("study", Modality.KINETIC, FindSettings(), rows=rows))
    pairs = {(t["k"], t["a"], t["b"]) for t in out}
    for k in ("0", "all"):
        assert {(k, "fresh+text", b) for b in ("id", "random", "fresh")} <= pairs
        assert (k, "tags+text", "default") in pairs
        assert (k, "fresh+text", "default") not in pairs  # not a with-population candidate
    t = next(t for t in out if (t["k"], t["a"], t["b"]) == ("0", "fresh+text", "fresh"))
    assert t["a_better"] == 8 and t["p"] < 0.05
