"""validate_bundle and `kuri-customizer validate`: a corpus of broken bundles, each with a clear
one-line problem naming its field or file, and fuzzing that never gets a traceback."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kuri_customizer.cli import main
from kuri_customizer.export.validate import trajectory_problems, validate_bundle


def _doc(bundle: Path) -> dict:
    return json.loads((bundle / "signals.json").read_text())


def _write(bundle: Path, doc: dict) -> None:
    (bundle / "signals.json").write_text(json.dumps(doc))


def _kinetic_csv(bundle: Path, signal: str = "idle") -> Path:
    return bundle / _doc(bundle)["signals"][signal]["kinetic"]["files"]["csv"]


def _wav(bundle: Path) -> Path:
    return bundle / _doc(bundle)["signals"]["idle"]["auditory"]["files"]["wav"]


def bad_json(b: Path) -> None:
    (b / "signals.json").write_text('{"schema_version": 1, "user": ')


def not_utf8(b: Path) -> None:
    (b / "signals.json").write_bytes(b"\xff\xfe\x00garbage")


def wrong_version(b: Path) -> None:
    d = _doc(b)
    d["schema_version"] = 2
    _write(b, d)


def wrong_type(b: Path) -> None:
    d = _doc(b)
    d["signals"]["idle"]["kinetic"]["samples"] = "fifty"
    _write(b, d)


def missing_signal(b: Path) -> None:
    d = _doc(b)
    del d["signals"]["has_info"]
    _write(b, d)


def wrong_slot(b: Path) -> None:
    d = _doc(b)
    d["signals"]["idle"]["kinetic"]["ref"] = "visual:4"
    _write(b, d)


def traversal(b: Path) -> None:
    d = _doc(b)
    d["signals"]["idle"]["kinetic"]["files"]["csv"] = "assets/../../../etc/passwd"
    _write(b, d)


def missing_csv(b: Path) -> None:
    _kinetic_csv(b).unlink()


def missing_png(b: Path) -> None:
    next(b.glob("assets/visual/*/frame_0002.png")).unlink()


def missing_gif(b: Path) -> None:
    next(b.glob("assets/visual/*/animation.gif")).unlink()


def truncated_wav(b: Path) -> None:
    p = _wav(b)
    p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])


def garbage_wav(b: Path) -> None:
    _wav(b).write_bytes(b"RIFF\x00\x00\x00\x00WAVEjunkjunk")


def out_of_range(b: Path) -> None:
    p = _kinetic_csv(b)
    lines = p.read_text().splitlines()
    t, pan, tilt, lids = lines[10].split(",")
    lines[10] = ",".join([t, "1.5", tilt, lids])
    p.write_text("\n".join(lines) + "\n")


def bad_number(b: Path) -> None:
    p = _kinetic_csv(b)
    lines = p.read_text().splitlines()
    lines[3] = lines[3].split(",")[0] + ",abc,0,0"
    p.write_text("\n".join(lines) + "\n")


def times_backwards(b: Path) -> None:
    p = _kinetic_csv(b)
    lines = p.read_text().splitlines()
    lines[4], lines[5] = lines[5], lines[4]
    p.write_text("\n".join(lines) + "\n")


def bad_header(b: Path) -> None:
    p = _kinetic_csv(b)
    p.write_text("t,a,b,c\n" + "\n".join(p.read_text().splitlines()[1:]) + "\n")


def corrupt_png(b: Path) -> None:
    next(b.glob("assets/visual/*/frame_0001.png")).write_bytes(b"\x89PNG\r\n\x1a\nbroken")


def no_json(b: Path) -> None:
    (b / "signals.json").unlink()


CORPUS: dict[str, tuple[Callable[[Path], None], str]] = {
    "bad_json": (bad_json, "invalid JSON at line 1"),
    "not_utf8": (not_utf8, "not UTF-8"),
    "wrong_version": (wrong_version, "schema_version: 2 is not supported; expected 1"),
    "wrong_type": (wrong_type, "signals.idle.kinetic.samples"),
    "missing_signal": (missing_signal, "'has_info' is a required property"),
    "wrong_slot": (wrong_slot, "signals.idle.kinetic"),
    "traversal": (traversal, "signals.idle.kinetic.files.csv"),
    "missing_csv": (missing_csv, "movement.csv: missing"),
    "missing_png": (missing_png, "frame_0002.png: missing"),
    "missing_gif": (missing_gif, "animation.gif: missing"),
    "truncated_wav": (truncated_wav, "sound.wav"),
    "garbage_wav": (garbage_wav, "not a readable WAV"),
    "out_of_range": (out_of_range, "pan = 1.5000 rad"),
    "bad_number": (bad_number, "'abc' is not a number"),
    "times_backwards": (times_backwards, "strictly increasing"),
    "bad_header": (bad_header, "header"),
    "corrupt_png": (corrupt_png, "frame_0001.png: not a readable image"),
    "no_json": (no_json, "signals.json: missing"),
}


def test_good_bundle_only_warns_about_velocity(bundle: Path) -> None:
    problems = validate_bundle(bundle)
    assert problems and all(p.severity == "warning" for p in problems)
    assert all("rad/s" in p.message and "searching.kinetic" in p.where for p in problems)


@pytest.mark.parametrize("case", sorted(CORPUS))
def test_broken_bundle_gives_clear_error(case: str, bundle: Path, tmp_path: Path, capsys) -> None:
    breaker, expected = CORPUS[case]
    broken = tmp_path / f"broken-{case}"
    shutil.copytree(bundle, broken)
    breaker(broken)
    problems = validate_bundle(broken)
    errors = [p for p in problems if p.is_error]
    assert errors, case
    text = "\n".join(str(p) for p in errors)
    assert expected in text, text
    assert all("\n" not in str(p) for p in problems)
    capsys.readouterr()
    code = main(["validate", str(broken)])
    out = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in out.err + out.out
    assert expected in out.err


def test_cli_ok_bundle_exit_zero(bundle: Path, capsys) -> None:
    assert main(["validate", str(bundle)]) == 0
    assert "0 errors" in capsys.readouterr().out
    assert main(["validate", str(bundle), "--json"]) == 0
    problems = json.loads(capsys.readouterr().out)
    assert {p["severity"] for p in problems} == {"warning"}


def test_nothing_there(tmp_path: Path) -> None:
    (p,) = validate_bundle(tmp_path / "nope")
    assert p.is_error and "no bundle here" in p.message


def test_trajectory_problems_pure() -> None:
    t = np.linspace(0, 1, 11)
    ok = np.zeros((11, 3))
    assert trajectory_problems(ok, t, where="x") == []
    fast = ok.copy()
    fast[5, 0] = 0.7  # 7 rad/s over 0.1 s
    (w,) = trajectory_problems(fast, t, where="x")
    assert w.severity == "warning" and "pan" in w.message
    low = ok.copy()
    low[2, 1] = -1.0
    errs = [p for p in trajectory_problems(low, t, where="x") if p.is_error]
    assert len(errs) == 1 and "tilt" in errs[0].message


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    doc=json_values,
    raw=st.binary(max_size=64),
    mutate=st.sampled_from(["doc", "raw", "field"]),
    key=st.sampled_from(["schema_version", "user", "signals", "created", "format"]),
)
def test_fuzz_signals_json_never_raises(
    bundle: Path, tmp_path_factory, doc, raw, mutate, key
) -> None:
    target = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(bundle, target / "b")
    b = target / "b"
    if mutate == "doc":
        (b / "signals.json").write_text(json.dumps(doc))
    elif mutate == "raw":
        (b / "signals.json").write_bytes(raw)
    else:
        d = _doc(b)
        d[key] = doc
        _write(b, d)
    problems = validate_bundle(b)
    assert all(isinstance(str(p), str) and "\n" not in str(p) for p in problems)
    # Random documents or bytes are never valid bundles, nor are these fields set to them.
    must_fail = key in ("schema_version", "signals", "format") or not isinstance(doc, str)
    if mutate != "field" or must_fail:
        assert any(p.is_error for p in problems)


@settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    cells=st.lists(
        st.lists(st.one_of(st.floats(), st.text(max_size=6)), min_size=0, max_size=5), max_size=8
    ),
    header=st.booleans(),
    cut=st.integers(min_value=0, max_value=4000),
)
def test_fuzz_trajectory_and_wav_files(bundle: Path, tmp_path_factory, cells, header, cut) -> None:
    target = tmp_path_factory.mktemp("fuzzcsv")
    shutil.copytree(bundle, target / "b")
    b = target / "b"
    rows = [",".join(str(c) for c in r) for r in cells]
    text = ("time,pan,tilt,eyelids\n" if header else "") + "\n".join(rows)
    _kinetic_csv(b).write_text(text)
    wav = _wav(b)
    wav.write_bytes(wav.read_bytes()[:cut])
    problems = validate_bundle(b)
    assert any(p.is_error for p in problems)
    assert all("\n" not in str(p) for p in problems)
