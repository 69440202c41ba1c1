"""``train``, ``embed`` and ``models`` through the CLI on the built library."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kuri_customizer.cli import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_train_embed_models(
    capsys: pytest.CaptureFixture[str], fresh_home: Path, study_dir: Path
) -> None:
    home = str(fresh_home)
    code, out, err = run(
        capsys, "train", "--modality", "kinetic", "--method", "clea", "--dim", "8", "--source", "study",
        "--study", str(study_dir), "--epochs", "2", "--threads", "1", "--json", "--data-dir", home,
    )  # fmt: skip
    assert code == 0, err
    (summary,) = json.loads(out)
    assert summary["name"] == "population.kinetic.all.clea.d8" and summary["version"] == 1
    assert summary["sets"]["train"] > 80 and summary["sets"]["val"] > 10
    assert summary["metrics"]["epochs_run"] == 2
    code, out, err = run(capsys, "embed", "--model", summary["name"], "--json", "--data-dir", home)
    assert code == 0, err
    info = json.loads(out)
    assert info["count"] == 2125 and info["dim"] == 8 and info["version"] == 1
    code, out, _ = run(capsys, "models", "--json", "--data-dir", home)
    assert [m["name"] for m in json.loads(out)] == [summary["name"]]


def test_user_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(capsys, "train", "--source", "study", "--data-dir", str(tmp_path))
    assert code == 2 and err.startswith("error: --study")
    code, _, err = run(capsys, "train", "--source", "web", "--data-dir", str(tmp_path))
    assert code == 2 and "--source" in err
    code, _, err = run(
        capsys, "embed", "--model", "nope.kinetic.all.clea.d8", "--data-dir", str(tmp_path)
    )
    assert code == 2 and "not found" in err
