"""The whole path with the real built-in library: signals set → export → validate → load."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kuri_customizer.cli import main
from kuri_customizer.export.bundle import load_bundle_signal

pytestmark = pytest.mark.slow


def test_real_library_bundle(fresh_home: Path, tmp_path: Path, capsys) -> None:
    d = str(fresh_home)
    assert (
        main(
            ["signals", "set", "-u", "ann", "--signal", "searching", "--kinetic", "kinetic:1337"]
            + ["--visual", "visual:12", "--auditory", "auditory:5", "--data-dir", d]
        )
        == 0
    )
    assert (
        main(
            [
                "signals",
                "set",
                "-u",
                "ann",
                "--signal",
                "idle",
                "--kinetic",
                "kinetic:99999",
                "--data-dir",
                d,
            ]
        )
        == 2
    )  # not in the library
    out = tmp_path / "bundle"
    assert main(["export", "-u", "ann", "-o", str(out), "--data-dir", d]) == 0
    doc = json.loads((out / "signals.json").read_text())
    entry = doc["signals"]["searching"]
    assert entry["kinetic"]["samples"] == 50 and entry["visual"]["frame_count"] >= 1
    assert entry["kinetic"]["name"] == (
        "Ticks step by step to the right and nods · blinks twice · bouncy"
    )
    assert entry["kinetic"]["study_name"] == "nod_tick right_Double Blink_elastic"
    assert "study_name" not in entry["visual"]
    assert doc["library_version"]
    capsys.readouterr()
    main(["validate", str(out)])
    text = capsys.readouterr()
    assert "error" not in text.err.replace("0 errors", "")
    visual, auditory, kinetic = load_bundle_signal(out, "searching")
    assert visual is not None and auditory is not None and kinetic is not None
    assert kinetic.duration_s == pytest.approx(5.0, abs=0.01)
