"""Load-independent budgets, flags for collapsed methods, and the run's bookkeeping."""

from __future__ import annotations

import csv
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from kuri_customizer.evaluation.features import TrainSettings, training_flag
from kuri_customizer.evaluation.runner import EvalSettings, run_evaluation
from kuri_customizer.names import Modality

TINY = EvalSettings(
    populations=("simulated",), modalities=(Modality.KINETIC,), methods=("random", "clea", "tags"),
    dims=(8,), seeds=1, n_queries=8, n_particles=64, noise_eps=(), noise_seeds=1,
    time_weighting=False, train=TrainSettings(epochs=3, recon_epochs=1, min_steps=2),
    sim_designers=4, sim_participants=3, sim_items=150, neural_epochs=3,
)  # fmt: skip


def _numbers(out: Path) -> tuple[list[dict[Any, Any]], list[tuple[Any, ...]]]:
    rows = list(csv.DictReader((out / "results.csv").open()))
    train = [
        (r["method"], r["dim"], r["epochs_run"], r["steps"], r["val_triplet_acc"])
        for r in csv.DictReader((out / "training.csv").open())
    ]
    return rows, train


@pytest.mark.slow
def test_same_numbers_beside_a_cpu_burner(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.cli import main

    args = ["evaluate", "--quick", "--data-dir", str(kinetic_home), "--methods", "random,clea",
            "--dims", "8", "--queries", "5", "--participants", "2", "--epochs", "4",
            "--sim-items", "80", "--noise-seeds", "1",
            "--threads", "1", "--no-progress"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "quiet")]) == 0
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        assert main([*args, "--out", str(tmp_path / "busy")]) == 0
    finally:
        burner.kill()
        burner.wait()
    quiet, busy = _numbers(tmp_path / "quiet"), _numbers(tmp_path / "busy")
    assert quiet[1] == busy[1] and any(int(t[3]) > 0 for t in quiet[1])  # same training
    assert len(quiet[0]) == len(busy[0]) > 0
    for a, b in zip(quiet[0], busy[0], strict=True):
        assert (a["method"], a["pid"], a["metric"]) == (b["method"], b["pid"], b["metric"])
        assert float(a["value"]) == pytest.approx(float(b["value"]), abs=1e-9)


def test_a_collapsed_method_is_flagged(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.evaluation.report import write_report

    s = replace(TINY, train=replace(TINY.train, epochs=0, min_steps=2))
    res = run_evaluation(s, data_dir=kinetic_home, study_dir=None, progress=False)
    flags = res.parts[0].flags()
    assert set(flags) == {("clea", 8)}  # random is untrained by design; tags/oracle train nothing
    assert "untrained state" in flags[("clea", 8)] and "0 optimizer steps" in flags[("clea", 8)]
    write_report(res, tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert "## Flagged methods" in md and "clea d=8: selected its untrained state" in md
    assert "⚑" in md
    summary = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert all(bool(r["flag"]) == (r["method"] == "clea") for r in summary)
    # a normally trained run is not flagged
    ok = run_evaluation(replace(TINY, methods=("clea",)), data_dir=kinetic_home, study_dir=None,
                        progress=False)  # fmt: skip
    assert not ok.parts[0].flags()


def test_training_flag_rules() -> None:
    assert training_flag({"method": "random", "steps": 0, "best_epoch": 0}, min_steps=30) == ""
    assert training_flag({"method": "clea", "steps": 40, "best_epoch": 40}, min_steps=30) == ""
    short = training_flag({"method": "ae", "steps": 12, "best_epoch": 3}, min_steps=30)
    assert short == "trained 12 optimizer steps (< 30 minimum)"
    picked0 = training_flag({"method": "clea", "steps": 90, "best_epoch": 0}, min_steps=30)
    assert "untrained state" in picked0 and "minimum" not in picked0


def test_merged_wall_time_is_the_span_not_the_sum(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.evaluation.report import merge_results, write_report

    res = run_evaluation(replace(TINY, methods=("tags",)), data_dir=kinetic_home,
                         study_dir=None, progress=False)  # fmt: skip
    assert res.started is not None and res.finished is not None and res.cpu_seconds > 0
    # two parts run side by side: 10 min each, the second started 2 min after the first
    for name, start in (("a", 1000.0), ("b", 1120.0)):
        write_report(replace(res, started=start, finished=start + 600.0, seconds=600.0),
                     tmp_path / name)  # fmt: skip
    merged = merge_results([tmp_path / "a", tmp_path / "b"])
    assert merged.seconds == pytest.approx(720.0)
    # both runs hold tags and the simulated runs' oracle: each method's rows count once
    for got, ran in zip(merged.parts, res.parts, strict=True):
        assert len(got.rows) == len(ran.rows) and len(got.curves) == len(ran.curves)
        assert {r["method"] for r in got.rows} == {"tags", "oracle"}
    # merged the other way round, the tables still list the methods in the usual order
    write_report(replace(res, parts=[replace(p, rows=[r for r in p.rows if r["method"] == "oracle"])
                                     for p in res.parts]), tmp_path / "o")  # fmt: skip
    reordered = merge_results([tmp_path / "o", tmp_path / "a"])
    assert list(dict.fromkeys(r["method"] for r in reordered.parts[0].rows)) == ["tags", "oracle"]
    write_report(merged, tmp_path / "m")
    md = (tmp_path / "m" / "report.md").read_text()
    assert "Run time: 12.0 min wall" in md and "20.0 min" not in md
    # an older run without its start/end: the wall time is said to be unknown, never summed
    old = replace(res, started=None, finished=None, seconds=600.0)
    write_report(old, tmp_path / "old")
    merged = merge_results([tmp_path / "a", tmp_path / "old"])
    write_report(merged, tmp_path / "m2")
    md = (tmp_path / "m2" / "report.md").read_text()
    assert "unknown" in md and "20.0 min" not in md


def test_progress_total_counts_the_work_done(
    kinetic_home: Path, study_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from kuri_customizer.evaluation.datasets import study_dataset
    from kuri_customizer.evaluation.features import subset_inputs
    from kuri_customizer.evaluation.runner import _Bar, dataset_units, evaluate_dataset
    from kuri_customizer.library import open_library
    from kuri_customizer.names import BUILTIN

    lib = open_library(kinetic_home, build=False, progress=False)
    table = subset_inputs(kinetic_home, lib, Modality.KINETIC,
                          lib.refs(Modality.KINETIC, collection=BUILTIN), progress=False)  # fmt: skip
    ds = study_dataset(lib, table, study_dir, Modality.KINETIC)
    s = replace(TINY, populations=("study",), methods=("random", "tags"), max_participants=2)
    assert dataset_units(ds, s) == 2 * 1 * (2 + 1)  # no `oracle` for study data
    bar = _Bar(dataset_units(ds, s), enabled=True)
    evaluate_dataset(ds, s, bar)
    assert bar._bar.n == bar._bar.total == 6
    bar.close()


def test_inputs_only_for_the_items_asked(kinetic_home: Path) -> None:
    import numpy as np

    from kuri_customizer.evaluation.features import subset_inputs
    from kuri_customizer.learning.features.inputs import cache_path, table_from_data
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    refs = lib.refs(Modality.KINETIC)[5:12]
    table = subset_inputs(kinetic_home, lib, Modality.KINETIC, refs, progress=False)
    assert table.refs == tuple(refs) and table.x.shape == (7, 50, 3)
    direct = table_from_data(Modality.KINETIC, refs, [lib.load(r) for r in refs])
    assert np.array_equal(table.x, direct.x)
    full = cache_path(kinetic_home, Modality.KINETIC, lib.version)
    assert not full.exists()  # the whole modality was not computed
    cached = list(full.parent.glob(f"{full.stem}-subset-*.npz"))
    assert cached
    again = subset_inputs(kinetic_home, lib, Modality.KINETIC, refs, progress=False)
    assert np.array_equal(again.x, table.x)


def test_inputs_of_a_subset_show_a_progress_bar(
    kinetic_home: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from kuri_customizer.evaluation.features import subset_inputs
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    refs = lib.refs(Modality.KINETIC)[40:46]
    table = subset_inputs(kinetic_home, lib, Modality.KINETIC, refs, progress=True)
    err = capsys.readouterr().err
    assert table.x.shape == (6, 50, 3)
    assert "kinetic inputs" in err and "6/6" in err  # counts only the items the run needs
