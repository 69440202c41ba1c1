"""End to end on tiny settings: datasets, the runner, the report files and the CLI."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.evaluation.features import TrainSettings
from kuri_customizer.evaluation.runner import EvalSettings, run_evaluation
from kuri_customizer.names import Modality

TINY = EvalSettings(
    populations=("simulated",), modalities=(Modality.KINETIC,), methods=("random", "clea", "tags"),
    dims=(8,), seeds=1, n_queries=10, n_particles=64, noise_eps=(0.0, 0.3), noise_seeds=1,
    train=TrainSettings(epochs=2, recon_epochs=1, patience=2, max_seconds=5.0),
    sim_designers=4, sim_participants=3, sim_items=150, neural_epochs=3,
)  # fmt: skip


def test_tiny_simulated_run_writes_every_output(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.evaluation.report import write_report

    res = run_evaluation(TINY, data_dir=kinetic_home, study_dir=None, progress=False)
    assert len(res.parts) == 1
    part = res.parts[0]
    methods = {r["method"] for r in part.rows}
    assert methods == {"random", "clea", "tags", "oracle"}
    metrics = {r["metric"] for r in part.rows}
    assert {
        "auc",
        "auc_mean",
        "tpa_test",
        "tpa_train",
        "explainability",
        "explainability_centered",
    } <= metrics
    assert all(0.0 <= r["value"] <= 1.0 for r in part.rows if r["metric"].startswith("tpa"))
    assert part.weighting and part.noise
    files = write_report(res, tmp_path / "out", command="kuri-customizer evaluate --tiny")
    for name in ("results.csv", "summary.csv", "curves.csv", "noise.csv", "training.csv", "tests.csv",
                 "settings.json", "report.md", "eval_simulated_kinetic_completeness.png",
                 "eval_simulated_kinetic_alignment.png", "eval_simulated_kinetic_noise.png"):  # fmt: skip
        assert name in files, name
    md = (tmp_path / "out" / "report.md").read_text()
    assert "| method | d=8 |" in md and "## Summary" in md and "p_bonf" in md
    rows = list(csv.DictReader((tmp_path / "out" / "results.csv").open()))
    assert len(rows) == len(part.rows)
    settings = json.loads((tmp_path / "out" / "settings.json").read_text())
    assert settings["settings"]["train"]["epochs"] == 2
    # a finished run can be merged with others (method subsets run in parallel)
    from kuri_customizer.evaluation.report import merge_results

    merged = merge_results([tmp_path / "out", tmp_path / "out"])
    # the same run twice: each method's rows count once, not twice
    assert len(merged.parts) == 1 and len(merged.parts[0].rows) == len(part.rows)
    assert merged.settings.methods == TINY.methods
    # curves start at the prior and have n_queries + 1 points
    q = sorted({int(r["query"]) for r in csv.DictReader((tmp_path / "out" / "curves.csv").open())})
    assert q == list(range(11))


def test_oracle_beats_random_on_simulated_users(kinetic_home: Path) -> None:
    from dataclasses import replace

    s = replace(
        TINY,
        methods=("random",),
        time_weighting=False,
        noise_eps=(),
        sim_participants=4,
        n_queries=30,
    )
    part = run_evaluation(s, data_dir=kinetic_home, study_dir=None, progress=False).parts[0]
    auc = {m: np.mean([r["value"] for r in part.rows if r["method"] == m and r["metric"] == "tpa_test"])
           for m in ("random", "oracle")}  # fmt: skip
    assert auc["oracle"] > auc["random"]


def test_cli_quick_tiny_run(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.cli import main

    out = tmp_path / "quick"
    code = main(["evaluate", "--quick", "--out", str(out), "--data-dir", str(kinetic_home),
                 "--methods", "random,tags", "--dims", "8", "--queries", "8", "--participants", "2",
                 "--epochs", "1", "--no-progress"])  # fmt: skip
    assert code == 0
    assert (out / "report.md").is_file() and (
        out / "eval_simulated_kinetic_alignment.png"
    ).is_file()


def test_cli_rejects_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kuri_customizer.cli import main

    assert main(["evaluate", "--out", str(tmp_path), "--methods", "nope"]) == 2
    assert "--methods" in capsys.readouterr().err
    assert main(["evaluate", "--out", str(tmp_path), "--population", "study"]) == 2
    assert "--study" in capsys.readouterr().err
    assert main(["evaluate", "--out", str(tmp_path), "--dims", "x"]) == 2


def test_study_dataset_kinetic(kinetic_home: Path, study_dir: Path) -> None:
    from kuri_customizer.evaluation.datasets import study_dataset
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    table = library_inputs(kinetic_home, lib, Modality.KINETIC)
    ds = study_dataset(lib, table, study_dir, Modality.KINETIC)
    assert len(ds.participants) == 14
    assert ds.train_sets and ds.val_sets
    assert not {s.user for s in ds.train_sets} & {s.user for s in ds.val_sets}
    for p in ds.participants:
        assert p.pairs.shape == (100, 2)
        assert p.exemplars and p.favorite == p.pairs[-1, 1]
        assert table.refs[p.favorite].modality is Modality.KINETIC


def test_study_visual_is_skipped_with_a_reason(kinetic_home: Path, study_dir: Path) -> None:
    from dataclasses import replace

    s = replace(TINY, populations=("study",), modalities=(Modality.VISUAL,))
    res = run_evaluation(s, data_dir=kinetic_home, study_dir=study_dir, progress=False)
    assert not res.parts
    assert "study" in res.skipped[0] and "import" in res.skipped[0]
