"""``kuri-customizer suggest``: argument checking and output, with stub features."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kuri_customizer.cli import main
from kuri_customizer.names import BehaviorRef


def test_unknown_user_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["suggest", "--user", "nobody", "--signal", "idle", "--data-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and "nobody" in err and err.count("\n") == 1


def test_bad_signal_and_top_are_rejected(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(["suggest", "--user", "a", "--signal", "sleeping", "--data-dir", str(tmp_path)]) == 2
    )
    assert "signal" in capsys.readouterr().err
    assert (
        main(
            [
                "suggest",
                "--user",
                "a",
                "--signal",
                "idle",
                "--top",
                "0",
                "--data-dir",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "--top" in capsys.readouterr().err
    bad_features = ["suggest", "--user", "a", "--signal", "idle", "--kinetic-features", "pca"]
    assert main([*bad_features, "--data-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--kinetic-features" in err and "tags+text" in err


def test_json_keeps_refs_and_text_prints_names(
    fresh_home: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The real library and store, the app's default features and prior."""
    from kuri_customizer.library import open_library
    from kuri_customizer.store import Store

    with Store.open(fresh_home) as store:
        store.user("ann")
        store.user("ben")
        opts = [BehaviorRef.builtin("kinetic", i) for i in (1, 2, 3)]
        store.log_query_answer("ann", "idle", "kinetic", opts, opts[1])
        store.finalize("ben", "idle", "kinetic", BehaviorRef.builtin("kinetic", 7))
    args = ["suggest", "--user", "ann", "--signal", "idle", "--top", "3"]
    code = main([*args, "--json", "--data-dir", str(fresh_home)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["modalities"]["kinetic"]["evidence"] == 1
    kin = out["modalities"]["kinetic"]["suggestions"]
    assert len(kin) == 3 and all(
        {"ref", "name", "score", "uncertainty", "explanation"} <= set(s) for s in kin
    )
    assert all(BehaviorRef.parse(s["ref"]).modality.value == "kinetic" for s in kin)
    assert {s["basis"] for s in out["modalities"]["visual"]["suggestions"]} == {"signal"}
    assert set(out["whole_signal"]["best"]) == {"visual", "auditory", "kinetic"}
    assert out["whole_signal"]["from_users"][0]["user"] == "ben"
    triples = out["whole_signal"]["triples"]
    assert triples and set(triples[0]["parts"]) == {"visual", "auditory", "kinetic"}
    code = main([*args, "-m", "kinetic", "--data-dir", str(fresh_home)])
    text = capsys.readouterr().out
    lib = open_library(fresh_home, build=False)
    try:
        name = lib.get(BehaviorRef.parse(kin[0]["ref"])).label
    finally:
        lib.close()
    assert code == 0 and "kinetic (evidence: 1)" in text and f"1. {name}" in text
    assert "kinetic:" not in text  # names, not refs
    # the other kinetic feature set, by flag: a valid ranking of its own
    code = main([*args, "-m", "kinetic", "--kinetic-features", "ae+tags", "--json",
                 "--data-dir", str(fresh_home)])  # fmt: skip
    other = json.loads(capsys.readouterr().out)["modalities"]["kinetic"]["suggestions"]
    assert code == 0 and len(other) == 3
    assert all(BehaviorRef.parse(s["ref"]).modality.value == "kinetic" for s in other)


def test_fresh_install_top_ten_differs_between_idle_and_searching(
    fresh_home: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from kuri_customizer.store import Store

    with Store.open(fresh_home) as store:
        store.user("new")
    tops = {}
    for signal in ("idle", "searching"):
        code = main(
            ["suggest", "--user", "new", "--signal", signal, "--top", "10", "--json",
             "--data-dir", str(fresh_home)]
        )  # fmt: skip
        assert code == 0
        out = json.loads(capsys.readouterr().out)
        tops[signal] = {
            m: [s["ref"] for s in b["suggestions"]] for m, b in out["modalities"].items()
        }
        assert all(len(v) == 10 for v in tops[signal].values())
    for m in ("visual", "auditory", "kinetic"):
        assert tops["idle"][m] != tops["searching"][m], m
