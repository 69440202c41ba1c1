"""``kuri-customizer suggest``: argument checking and output, with stub features."""

from __future__ import annotations

import json

import numpy as np

from kuri_customizer.cli import main
from kuri_customizer.names import BehaviorRef


def test_unknown_user_is_a_one_line_error(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(["suggest", "--user", "nobody", "--signal", "idle", "--data-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and "nobody" in err and err.count("\n") == 1


def test_bad_signal_and_top_are_rejected(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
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


def test_json_output_with_stub_features(tmp_path, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from kuri_customizer.learning import suggest as suggest_mod
    from kuri_customizer.store import Store

    rng = np.random.default_rng(0)
    feats = {
        m: rng.standard_normal((300, 8)).astype(np.float32)
        for m in ("visual", "auditory", "kinetic")
    }

    def provider(data_dir, lib, *, user=None):  # type: ignore[no-untyped-def]
        return lambda m, s: ([BehaviorRef.builtin(m, i) for i in range(300)], feats[m.value])

    monkeypatch.setattr(suggest_mod, "library_features_provider", provider)
    monkeypatch.setattr("kuri_customizer.library.open_library", lambda *a, **k: object())
    with Store.open(tmp_path) as store:
        store.user("ann")
        store.user("ben")
        opts = [BehaviorRef.builtin("kinetic", i) for i in (1, 2, 3)]
        store.log_query_answer("ann", "idle", "kinetic", opts, opts[1])
        store.finalize("ben", "idle", "kinetic", BehaviorRef.builtin("kinetic", 7))
    code = main(
        [
            "suggest",
            "--user",
            "ann",
            "--signal",
            "idle",
            "--top",
            "3",
            "--json",
            "--data-dir",
            str(tmp_path),
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["modalities"]["kinetic"]["evidence"] == 1
    kin = out["modalities"]["kinetic"]["suggestions"]
    assert len(kin) == 3 and all(
        {"ref", "score", "uncertainty", "explanation"} <= set(s) for s in kin
    )
    assert set(out["whole_signal"]["best"]) == {"visual", "auditory", "kinetic"}
    assert out["whole_signal"]["from_users"][0]["user"] == "ben"
    code = main(
        [
            "suggest",
            "--user",
            "ann",
            "--signal",
            "idle",
            "-m",
            "kinetic",
            "--data-dir",
            str(tmp_path),
        ]
    )
    text = capsys.readouterr().out
    assert code == 0 and "kinetic (evidence: 1)" in text and "1." in text
