"""The ``library`` commands, run through the real entry point (``cli.main``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from kuri_customizer.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_stats_json(capsys, fresh_home) -> None:
    code, out, _ = run(capsys, "library", "stats", "--json", "--data-dir", str(fresh_home))
    assert code == 0
    stats = json.loads(out)
    assert stats["modalities"]["kinetic"] == 2125
    assert stats["sources"]["builtin"]["kinetic"] == 2125


def test_search_json_and_text(capsys, fresh_home) -> None:
    args = [
        "library",
        "search",
        "look left",
        "--modality",
        "kinetic",
        "--tag",
        "blink",
        "--limit",
        "7",
    ]
    code, out, _ = run(capsys, *args, "--json", "--data-dir", str(fresh_home))
    assert code == 0
    hits = json.loads(out)
    assert len(hits) == 7 and all("blink" in h["tags"] and h["modality"] == "kinetic" for h in hits)
    assert hits[0]["ref"].startswith("kinetic:")
    code, out, _ = run(capsys, *args, "--data-dir", str(fresh_home))
    assert code == 0 and len(out.strip().splitlines()) == 7
    code, _, err = run(
        capsys, "library", "search", "x", "--limit", "500", "--data-dir", str(fresh_home)
    )
    assert code == 2 and err.startswith("error: limit")


def test_show_kinetic_data_json(capsys, fresh_home) -> None:
    code, out, _ = run(
        capsys, "library", "show", "kinetic:5", "--data", "--json", "--data-dir", str(fresh_home)
    )
    assert code == 0
    rec = json.loads(out)
    assert rec["name"] == "Shakes its head no, a little · blinks · steady"
    assert rec["study_name"] == "None_shake head no small_Blink_lin"
    traj = np.array(rec["data"]["trajectory"])
    assert traj.shape == (50, 3)
    assert rec["data"]["columns"] == ["pan", "tilt", "eyelids"]


def test_show_visual_summary(capsys, fresh_home) -> None:
    code, out, _ = run(
        capsys, "library", "show", "visual:10", "--data", "--json", "--data-dir", str(fresh_home)
    )
    if code != 0:
        pytest.skip("no builtin visual library in this checkout")
    data = json.loads(out)["data"]
    assert data["kind"] == "visual" and data["shape"][-1] == 3 and data["fps"] > 0


def test_errors_are_one_line(capsys, fresh_home) -> None:
    for argv in (
        ["library", "show", "kinetic:99999"],
        ["library", "show", "not-a-ref"],
        ["library", "show", "nosuch/kinetic:1"],
        ["library", "thumbnail", "kinetic:99999", "-o", str(fresh_home / "x.png")],
        [
            "library",
            "import",
            str(fresh_home / "missing"),
            "--modality",
            "visual",
            "--collection",
            "c",
        ],
        ["library", "tags", "--modality", "smell"],
    ):
        code, out, err = run(capsys, *argv, "--data-dir", str(fresh_home))
        assert code != 0, argv
        assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, (argv, err)


def test_thumbnail_command(capsys, fresh_home, tmp_path) -> None:
    target = tmp_path / "k.png"
    code, out, _ = run(
        capsys,
        "library",
        "thumbnail",
        "kinetic:1337",
        "-o",
        str(target),
        "--data-dir",
        str(fresh_home),
    )
    assert code == 0 and target.is_file()
    with Image.open(target) as im:
        assert im.size == (128, 96)


def test_import_then_tags(capsys, fresh_home, tmp_path) -> None:
    d = tmp_path / "moves"
    d.mkdir()
    (d / "wave_hello.csv").write_text("pan,tilt,eyelids\n0,0,0.1\n0.3,0,0.1\n0,0,0.1\n")
    (d / "too_far.csv").write_text("pan,tilt,eyelids\n0,0,0.1\n2.0,0,0.1\n")
    code, out, err = run(
        capsys,
        "library",
        "import",
        str(d),
        "--modality",
        "kinetic",
        "--collection",
        "mine",
        "--json",
        "--data-dir",
        str(fresh_home),
    )
    assert code == 0
    rep = json.loads(out)
    assert rep["imported"] == ["mine/kinetic:1"]
    assert rep["skipped"][0]["file"] == "too_far.csv" and "pan" in rep["skipped"][0]["reason"]
    code, out, _ = run(
        capsys,
        "library",
        "tags",
        "--modality",
        "kinetic",
        "--collection",
        "mine",
        "--json",
        "--data-dir",
        str(fresh_home),
    )
    assert code == 0 and {t["tag"] for t in json.loads(out)} == {"wave", "hello"}
    code, out, _ = run(
        capsys, "library", "search", "hello", "--json", "--data-dir", str(fresh_home)
    )
    assert [h["ref"] for h in json.loads(out)] == ["mine/kinetic:1"]
    code, out, _ = run(
        capsys,
        "library",
        "show",
        "mine/kinetic:1",
        "--data",
        "--json",
        "--data-dir",
        str(fresh_home),
    )
    assert code == 0 and json.loads(out)["data"]["trajectory"][1] == [0.3, 0.0, 0.1]


def test_build_command_up_to_date(capsys, fresh_home) -> None:
    code, out, _ = run(capsys, "library", "build", "--json", "--data-dir", str(fresh_home))
    assert code == 0
    built = json.loads(out)["built"]
    assert "records" not in built["kinetic"]


def test_remove_collection(capsys, fresh_home, tmp_path) -> None:
    d = tmp_path / "m"
    d.mkdir()
    (d / "a.csv").write_text("pan,tilt,eyelids\n0,0,0.1\n0.1,0,0.1\n")
    home = ["--data-dir", str(fresh_home)]
    assert run(capsys, "library", "import", str(d), "-m", "kinetic", "-c", "gone", *home)[0] == 0
    assert (fresh_home / "cache/imported/gone/kinetic").is_dir()
    code, out, _ = run(capsys, "library", "remove", "gone", "--json", *home)
    assert code == 0 and json.loads(out)["removed"] == 1
    assert not (fresh_home / "cache/imported/gone/kinetic").exists()
    code, _, err = run(capsys, "library", "remove", "gone", *home)
    assert code == 2 and err.startswith("error: collection")
    code, out, _ = run(capsys, "library", "stats", "--json", *home)
    assert "gone" not in json.loads(out)["sources"]
