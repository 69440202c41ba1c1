"""The export-area commands through the real CLI entry point: one line per error, no traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from export_fakes import FakeLibrary

from kuri_customizer.cli import main
from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.store import Store


@pytest.fixture(autouse=True)
def fake_open_library(monkeypatch: pytest.MonkeyPatch) -> None:
    import kuri_customizer.library as library

    class Lib(FakeLibrary):
        def count(
            self, modality: Modality | str | None = None, *, collection: str | None = None
        ) -> int:
            return 1000

        def close(self) -> None:
            pass

    monkeypatch.setattr(library, "open_library", lambda *a, **k: Lib())


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(list(argv))
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    return code, out.out, out.err


def test_signals_set_show(tmp_path: Path, capsys) -> None:
    d = str(tmp_path)
    code, out, _ = run(
        capsys,
        "signals",
        "set",
        "--user",
        "ann",
        "--signal",
        "has-info",
        "--kinetic",
        "kinetic:12",
        "--visual",
        "none",
        "--data-dir",
        d,
    )
    assert code == 0 and "has_info.kinetic = kinetic:12" in out
    code, out, _ = run(capsys, "signals", "show", "--user", "ann", "--json", "--data-dir", d)
    doc = json.loads(out)
    assert doc["signals"]["has_info"] == {
        "visual": "none",
        "auditory": None,
        "kinetic": "kinetic:12",
    }
    code, out, _ = run(capsys, "signals", "show", "--user", "ann", "--data-dir", d)
    assert code == 0 and "kinetic:12" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--signal", "dance", "--kinetic", "kinetic:1"], "--signal: unknown signal 'dance'"),
        (["--signal", "idle", "--kinetic", "visual:1"], "--kinetic: visual:1 is a visual behavior"),
        (["--signal", "idle", "--kinetic", "kin:x"], "is not a behavior reference"),
        (["--signal", "idle"], "give at least one of"),
        (["--signal", "idle", "--kinetic", "kinetic:5000"], "kinetic:5000"),
    ],
)
def test_signals_set_errors(tmp_path: Path, capsys, argv: list[str], message: str) -> None:
    code, _, err = run(
        capsys, "signals", "set", "--user", "ann", *argv, "--data-dir", str(tmp_path)
    )
    assert code == 2 and message in err and err.count("\n") == 1


def test_export_validate_import_round_trip(tmp_path: Path, capsys) -> None:
    d = str(tmp_path / "home")
    for sig, ref in (("idle", "kinetic:2"), ("searching", "kinetic:4")):
        assert (
            run(
                capsys,
                "signals",
                "set",
                "-u",
                "ann",
                "--signal",
                sig,
                "--kinetic",
                ref,
                "--data-dir",
                d,
            )[0]
            == 0
        )
    run(
        capsys,
        "signals",
        "set",
        "-u",
        "ann",
        "--signal",
        "idle",
        "--visual",
        "visual:1",
        "--auditory",
        "auditory:9",
        "--data-dir",
        d,
    )
    out_dir = tmp_path / "bundle"
    code, out, _ = run(capsys, "export", "--user", "ann", "-o", str(out_dir), "--data-dir", d)
    assert code == 0 and out.strip() == str(out_dir)
    assert run(capsys, "validate", str(out_dir))[0] == 0
    code, out, _ = run(capsys, "export", "--user", "ann", "--zip", "--data-dir", d)
    zipped = Path(out.strip())
    assert code == 0 and zipped.suffix == ".zip" and zipped.parent == Path(d) / "exports"
    code, out, _ = run(capsys, "import-signals", str(zipped), "--user", "bob", "--data-dir", d)
    assert code == 0 and "imported 4 behaviors" in out
    with Store.open(Path(d)) as store:
        assert store.final_signals("bob")[Signal.IDLE][Modality.AUDITORY] == BehaviorRef.parse(
            "auditory:9"
        )


def test_export_errors(tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "export", "--user", "ghost", "--data-dir", str(tmp_path))
    assert code == 2 and "ghost" in err
    code, _, err = run(
        capsys, "import-signals", str(tmp_path / "none"), "--user", "x", "--data-dir", str(tmp_path)
    )
    assert code == 2 and "no bundle here" in err


def test_user_list_and_delete(tmp_path: Path, capsys) -> None:
    d = tmp_path / "home"
    with Store.open(d) as store:
        pid = store.log_presented(
            "ann", "idle", "visual", ["visual:1", "visual:2"], context="search"
        )
        store.log_try("ann", pid, "visual:2")
        store.finalize("ann", "idle", "visual", "visual:2")
        store.user("bob")
    (d / "models" / "features").mkdir(parents=True)
    model = d / "models" / "features" / "user-ann.visual.all.clea.d8.pt"
    model.write_bytes(b"m")
    other = d / "models" / "features" / "user-bob.visual.all.clea.d8.pt"
    other.write_bytes(b"m")
    (d / "cache" / "learning").mkdir(parents=True)
    emb = d / "cache" / "learning" / "emb-user-ann.visual.all.clea.d8-abc.npz"
    emb.write_bytes(b"e")
    emb_other = d / "cache" / "learning" / "emb-user-annabel.visual.all.clea.d8-abc.npz"
    emb_other.write_bytes(b"e")
    (d / "exports").mkdir()
    export = d / "exports" / "kuri-signals-ann-20260101-000000.zip"
    export.write_bytes(b"z")
    with Store.open(d) as store:  # exports are deleted by record of ownership, not by name
        store.record_file("ann", "exports/kuri-signals-ann-20260101-000000.zip", kind="export")
    unrecorded = d / "exports" / "kuri-signals-ann-20260101-000001.zip"
    unrecorded.write_bytes(b"z")
    code, out, _ = run(capsys, "user", "list", "--json", "--data-dir", str(d))
    rows = json.loads(out)
    assert [r["name"] for r in rows] == ["ann", "bob"]
    assert rows[0]["tries"] == 1 and rows[0]["finalized"] == 1
    code, _, err = run(capsys, "user", "delete", "ghost", "--yes", "--data-dir", str(d))
    assert code == 2 and "ghost" in err
    code, out, _ = run(capsys, "user", "delete", "ann", "--yes", "--data-dir", str(d))
    assert code == 0 and "3 files" in out
    assert not model.exists() and not export.exists() and not emb.exists()
    assert other.exists() and emb_other.exists() and unrecorded.exists()
    code, out, _ = run(capsys, "user", "list", "--data-dir", str(d))
    assert "ann" not in out and "bob" in out


def test_hostile_user_name_stays_in_the_data_dir(tmp_path: Path, capsys) -> None:
    d = tmp_path / "home"
    evil = "../../etc/<b>x</b>"
    code, _, _ = run(
        capsys,
        "signals",
        "set",
        "-u",
        evil,
        "--signal",
        "idle",
        "--kinetic",
        "kinetic:2",
        "--data-dir",
        str(d),
    )
    assert code == 0
    code, out, _ = run(capsys, "export", "-u", evil, "--zip", "--data-dir", str(d))
    path = Path(out.strip())
    assert code == 0 and path.parent == d / "exports" and "/" not in path.name
    assert path.resolve().is_relative_to(d.resolve())
    code, out, _ = run(capsys, "user", "delete", evil, "--yes", "--data-dir", str(d))
    assert code == 0 and "1 files" in out and not path.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home"]
