"""``robot check``, ``play`` and ``render`` from the command line; errors are one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.cli import main
from kuri_customizer.library.records import KineticData
from kuri_customizer.robot.recorder import load_recording


@pytest.fixture(autouse=True)
def _home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("KURI_CUSTOMIZER_HOME", str(tmp_path / "home"))


def run(capsys: pytest.CaptureFixture, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_robot_check_json(capsys) -> None:
    code, out, _ = run(capsys, "robot", "check", "--limit", "4", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["summary"]["count"] == 4 and doc["summary"]["within_bounds"] == 4
    b = doc["behaviors"][2]
    assert b["ref"] == "kinetic:2" and b["feasible"] is False
    assert b["violations"] == ["pan speed 3.33 rad/s"]
    assert max(b["rms_reference"]) <= 0.02


def test_robot_check_table_with_files(capsys, tmp_path: Path) -> None:
    good = tmp_path / "good.csv"
    t = np.linspace(0, 2, 21)
    rows = ["time,pan,tilt,eyelids"] + [f"{x:.3f},{0.3 * np.sin(x):.4f},0,0.1" for x in t]
    good.write_text("\n".join(rows) + "\n")
    code, out, _ = run(capsys, "robot", "check", "--backend", "pybullet", "--file", str(good))
    assert code == 0
    assert str(good) in out and "1 behaviors, 1 feasible" in out


@pytest.mark.parametrize(
    "content, message",
    [
        ("pan,tilt\n0,0\n", "lacks column"),
        ("pan,tilt,eyelids\n0,0,0.1\n0,abc,0.1\n", "not a number"),
        ("pan,tilt,eyelids\n0,0,0.1\n3,0,0.1\n", "outside Kuri's working range"),
    ],
)
def test_bad_trajectory_files(capsys, tmp_path: Path, content: str, message: str) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    for argv in (("robot", "check", "--file", str(bad)), ("play", str(bad), "--fast")):
        code, _, err = run(capsys, *argv)
        assert code == 2
        assert err.startswith("error: ") and str(bad) in err and message in err
        assert len(err.strip().splitlines()) == 1


def test_bad_npy_and_missing_file(capsys, tmp_path: Path) -> None:
    npy = tmp_path / "t.npy"
    np.save(npy, np.zeros((4, 2)))
    code, _, err = run(capsys, "play", str(npy), "--fast")
    assert code == 2 and "t.npy" in err and "(T, 3)" in err
    code, _, err = run(capsys, "play", str(tmp_path / "none.csv"), "--fast")
    assert code == 2 and "no such trajectory file" in err


@pytest.mark.parametrize(
    "argv, message",
    [
        (("play", "kinetic:99999", "--fast"), "kinetic:99999: no such behavior"),
        (("play", "wiggle", "--fast"), "'wiggle' is not a behavior reference"),
        (("play", "kinetic:1", "kinetic:2", "--fast"), "at most one per modality"),
        (("play", "kinetic:1", "--record", "out.txt"), "ending in .npz"),
        (("play", "kinetic:1", "--loop", "--fast"), "--cycles"),
        (("play", "kinetic:1", "--dry-run"), "--output ros"),
        (("play",), "at least one behavior"),
        (("robot", "check", "--backend", "gazebo", "--limit", "1"), "unknown 'gazebo'"),
        (("render", "kinetic:1", "--pose", "1,2"), "PAN,TILT,EYELIDS"),
    ],
)
def test_bad_arguments_give_one_line(capsys, argv: tuple[str, ...], message: str) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1


def test_play_fast_records(capsys, tmp_path: Path) -> None:
    out_file = tmp_path / "run.npz"
    code, out, _ = run(capsys, "play", "kinetic:83", "--fast", "--record", str(out_file), "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["joint_ticks"] == 151 and doc["reason"] == "finished"
    z = load_recording(out_file)
    assert z["commanded"].shape == (151, 3) and z["executed"].shape == (151, 3)
    assert np.abs(z["executed"] - z["commanded"]).max() < 0.02


def test_play_a_bundle_signal_with_ros_output(capsys, monkeypatch, tmp_path: Path) -> None:
    import kuri_customizer.export.bundle as bundle
    import kuri_customizer.export.ros_output as ros

    kin = KineticData(trajectory=np.tile([0.0, 0.0, 0.1], (11, 1)), rate=10.0)
    seen: dict = {}

    def fake_load(path: Path, signal: str):
        seen["args"] = (Path(path), signal)
        return None, None, kin

    class FakeRos:
        def __init__(self, dry_run: bool) -> None:
            seen["dry_run"] = dry_run

        def set_signal(self, *, visual=None, auditory=None, kinetic=None) -> None:
            seen["kinetic"] = kinetic

        def on_start(self, info: dict) -> None:
            seen["started"] = True

    monkeypatch.setattr(bundle, "load_bundle_signal", fake_load)
    monkeypatch.setattr(ros, "RosOutput", FakeRos)
    cfg = tmp_path / "bundle.zip"
    code, out, err = run(
        capsys,
        "play",
        "--config",
        str(cfg),
        "--signal",
        "idle",
        "--output",
        "ros",
        "--dry-run",
        "--fast",
    )
    assert code == 0, err
    # The ROS output gets the whole movement up front (one timed goal per controller).
    assert seen == {"args": (cfg, "idle"), "dry_run": True, "kinetic": kin, "started": True}
    assert "31 joint ticks" in out or "joint ticks" in out


def test_render_pose_png(capsys, tmp_path: Path) -> None:
    from PIL import Image

    png = tmp_path / "k.png"
    code, out, err = run(
        capsys, "render", "--pose", "0.3,0.1,0.2", "-o", str(png), "--width", "96", "--height", "80"
    )
    assert code == 0, err
    img = np.asarray(Image.open(png))
    assert img.shape == (80, 96, 3) and img.std() > 5  # not a blank image


def test_robot_check_an_imported_collection(capsys, tmp_path: Path) -> None:
    from kuri_customizer.library import open_library
    from kuri_customizer.library.importers import import_collection

    folder = tmp_path / "moves"
    folder.mkdir()
    t = np.linspace(0, 2, 21)
    for name, amp in (("slow.csv", 0.2), ("fast.csv", 0.7)):
        speed = 4 * np.pi if name == "fast.csv" else np.pi  # fast: up to 8.8 rad/s on pan
        rows = ["time,pan,tilt,eyelids"] + [
            f"{x:.3f},{amp * np.sin(speed * x):.4f},0,0.1" for x in t
        ]
        (folder / name).write_text("\n".join(rows) + "\n")
    home = tmp_path / "lib"
    lib = open_library(home, build=False, progress=False)
    try:
        import_collection(lib, folder, modality="kinetic", collection="mine", in_process=True)
    finally:
        lib.close()
    code, out, err = run(
        capsys, "robot", "check", "--collection", "mine", "--data-dir", str(home), "--json"
    )
    assert code == 0, err
    doc = json.loads(out)
    assert [b["ref"] for b in doc["behaviors"]] == ["mine/kinetic:0", "mine/kinetic:1"]
    assert [b["feasible"] for b in doc["behaviors"]] == [False, True]  # sorted: fast, slow
    code, _, err = run(capsys, "robot", "check", "--collection", "nosuch", "--data-dir", str(home))
    assert code == 2 and "nosuch" in err


def test_render_mid_behavior_differs_from_neutral(capsys, tmp_path: Path) -> None:
    from PIL import Image

    a, b = tmp_path / "a.png", tmp_path / "b.png"
    size = ("--width", "64", "--height", "64")
    assert run(capsys, "render", "-o", str(a), *size)[0] == 0
    assert run(capsys, "render", "kinetic:630", "--time", "2.6", "-o", str(b), *size)[0] == 0
    diff = np.abs(np.asarray(Image.open(a), float) - np.asarray(Image.open(b), float))
    assert diff.mean() > 0.5  # the head turned and the lids dropped
