"""Datasets from the tool's own `study export` CSVs (docs/data-schema.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation.datasets import export_dataset, is_export_dir
from kuri_customizer.names import Modality


def _export(folder: Path) -> Path:
    folder.mkdir()
    sets = ["set_id,user,signal,modality,context,time,explored,ignored,shown"]
    for k, user in enumerate(["ann", "bob", "cy"]):
        ex = f"kinetic:{k};kinetic:{k + 10}"
        ig = ";".join(f"kinetic:{i}" for i in range(100 + 5 * k, 105 + 5 * k))
        sets.append(f"{k},{user},idle,kinetic,search,{10.0 * k},{ex},{ig},7")
    sets.append("9,ann,idle,visual,search,5.0,visual:1;visual:2,visual:3,3")
    (folder / "presented_sets.csv").write_text("\n".join(sets) + "\n")
    rk = ["ranking_id,user,signal,modality,trial,position,rank,ref,condition,time"]
    for trial in range(3):
        for pos in range(5):
            rk.append(
                f"{trial + 1},dee,idle,kinetic,{trial},{pos},{pos},kinetic:{200 + 5 * trial + pos},,1.0"
            )
    (folder / "rankings.csv").write_text("\n".join(rk) + "\n")
    (folder / "final_signals.csv").write_text(
        "user,signal,visual,auditory,kinetic,time\nann,idle,none,,kinetic:5,1\ndee,idle,,,kinetic:7,2\n"
    )
    return folder


def test_export_dataset(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.library import open_library

    folder = _export(tmp_path / "export")
    assert is_export_dir(folder)
    lib = open_library(kinetic_home, build=False, progress=False)
    table = library_inputs(kinetic_home, lib, Modality.KINETIC)
    ds = export_dataset(lib, table, folder, Modality.KINETIC)
    assert len(ds.train_sets) == 3 and ds.train_times == [0.0, 10.0, 20.0]
    (p,) = ds.participants
    assert p.pid == "user:dee" and p.pairs.shape == (30, 2)
    assert table.refs[p.favorite].id == 214
    assert [table.refs[i].id for i in p.exemplars] == [5]  # dee's own final signal is excluded


def test_export_dataset_missing_file(kinetic_home: Path, tmp_path: Path) -> None:
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.library import open_library

    lib = open_library(kinetic_home, build=False, progress=False)
    table = library_inputs(kinetic_home, lib, Modality.KINETIC)
    with pytest.raises(KuriError, match="study export"):
        export_dataset(lib, table, tmp_path, Modality.KINETIC)
