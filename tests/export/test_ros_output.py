"""ROS output: goals keep the trajectory's timing and joint names, velocities stay in limits;
dry-run prints them; the screen page serves the animation."""

from __future__ import annotations

import io
import json
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from export_fakes import kinetic_data, visual_data
from hypothesis import given, settings
from hypothesis import strategies as st

from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.export.ros_output import (
    EYELIDS_ACTION,
    HEAD_ACTION,
    RosOutput,
    build_goals,
    chest_light_colors,
    ros_output_for_bundle,
)
from kuri_customizer.export.screen import ScreenServer
from kuri_customizer.library.records import JOINT_MAX, JOINT_MIN, JOINT_VELOCITY_LIMIT, KineticData


def test_goals_joint_names_and_timing() -> None:
    kin = kinetic_data(1, fast=True)
    head, lids = build_goals(kin, lead_in_s=0.25)
    assert head["action"] == HEAD_ACTION and lids["action"] == EYELIDS_ACTION
    assert head["trajectory"]["joint_names"] == ["head_1_joint", "head_2_joint"]
    assert lids["trajectory"]["joint_names"] == ["eyelids_joint"]
    for goal in (head, lids):
        pts = goal["trajectory"]["points"]
        assert len(pts) == len(kin.trajectory)
        tfs = np.array([p["time_from_start"] for p in pts])
        assert np.all(np.diff(tfs) > 0)
        np.testing.assert_allclose(tfs - tfs[0], kin.t - kin.t[0], atol=1e-6)
        assert tfs[0] == pytest.approx(0.25)
    np.testing.assert_allclose(
        [p["positions"] for p in head["trajectory"]["points"]], kin.trajectory[:, :2], atol=1e-6
    )
    vel = np.array([p["velocities"] for p in head["trajectory"]["points"]])
    assert np.all(np.abs(vel) <= JOINT_VELOCITY_LIMIT[:2] + 1e-9)
    assert np.abs(vel).max() == pytest.approx(2.0)  # the fast movement saturates


@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(st.floats(0.01, 0.5), min_size=1, max_size=40),
    seed=st.integers(0, 2**16),
    lead=st.floats(0.0, 1.0),
)
def test_goals_properties(steps: list[float], seed: int, lead: float) -> None:
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    traj = rng.uniform(-1.5, 1.5, (len(t), 3))
    goals = build_goals(KineticData(trajectory=traj, rate=1.0, times=t), lead_in_s=lead)
    for goal, cols in zip(goals, ((0, 1), (2,)), strict=True):
        pts = goal["trajectory"]["points"]
        tfs = np.array([p["time_from_start"] for p in pts])
        assert tfs[0] > 0 and np.all(np.diff(tfs) > 0)
        pos = np.array([p["positions"] for p in pts])
        vel = np.array([p["velocities"] for p in pts])
        assert np.all(pos >= JOINT_MIN[list(cols)] - 1e-9) and np.all(
            pos <= JOINT_MAX[list(cols)] + 1e-9
        )
        assert np.all(np.abs(vel) <= JOINT_VELOCITY_LIMIT[list(cols)] + 1e-9)


def test_bad_trajectories_are_clear() -> None:
    with pytest.raises(ValidationError, match="strictly increase"):
        build_goals(KineticData(np.zeros((3, 3)), 1.0, times=np.array([0.0, 1.0, 1.0])))
    with pytest.raises(ValidationError, match="shape"):
        build_goals(KineticData(np.zeros((3, 2)), 1.0))
    with pytest.raises(ValidationError, match="finite"):
        build_goals(KineticData(np.full((3, 3), np.nan), 1.0))


def test_dry_run_prints_goals_as_json() -> None:
    buf = io.StringIO()
    out = RosOutput(dry_run=True, chest_light=True, stream=buf)
    kin = kinetic_data(2)
    vis = visual_data(1)
    out.set_signal(kinetic=kin, visual=vis)
    out.on_start({"kinetic": "kinetic:2"})
    for i, frame in enumerate(vis.frames):
        out.on_frame(i / vis.fps, i, frame)
    out.on_joints(0.0, np.zeros(3), np.zeros(3))
    assert out.on_sound(0.0, None) is None  # type: ignore[arg-type]
    out.on_stop(1.0, "finished")
    lines = [json.loads(x) for x in buf.getvalue().splitlines()]
    assert [g["action"] for g in lines[:2]] == [HEAD_ACTION, EYELIDS_ACTION]
    assert lines[:2] == build_goals(kin)
    assert lines[2]["stopped"] == "finished" and lines[2]["chest_light_frames"] == 4
    np.testing.assert_array_equal([c for _, c in out.chest], chest_light_colors(vis.frames))


def test_chest_light_is_mean_colour() -> None:
    frames = np.zeros((2, 4, 4, 3), np.uint8)
    frames[1, :, :, 0] = 200
    frames[1, :2, :, 2] = 100
    np.testing.assert_array_equal(chest_light_colors(frames), [[0, 0, 0], [200, 0, 50]])


def test_without_ros_says_what_to_install() -> None:
    try:
        import rospy  # type: ignore[import-not-found]  # noqa: F401

        pytest.skip("rospy is installed here")
    except ImportError:
        pass
    with pytest.raises(KuriError, match="apt install ros-.*rospy.*--dry-run"):
        RosOutput(dry_run=False)


def test_screen_server_serves_page_and_gif(bundle: Path) -> None:
    buf = io.StringIO()
    out, visual, _, kinetic = ros_output_for_bundle(bundle, "idle", dry_run=True, stream=buf)
    assert out.screen is not None and visual is not None and kinetic is not None
    try:
        assert out.screen.host == "127.0.0.1"
        page = urllib.request.urlopen(out.screen.url, timeout=5).read().decode()
        assert "animation.gif" in page
        before = urllib.request.urlopen(out.screen.url + "animation.gif", timeout=5).read()
        out.on_start({})
        gif = urllib.request.urlopen(out.screen.url + "animation.gif", timeout=5).read()
        assert gif.startswith(b"GIF8") and gif != before
        assert gif == next(bundle.glob("assets/visual/*/animation.gif")).read_bytes()
        state = json.loads(urllib.request.urlopen(out.screen.url + "state.json", timeout=5).read())
        assert state["version"] >= 1
        out.on_stop(5.0, "finished")
        assert len(buf.getvalue().splitlines()) == 3
    finally:
        out.screen.stop()


def test_screen_port_in_use_is_clear() -> None:
    with ScreenServer() as first, pytest.raises(KuriError, match="cannot listen"):
        ScreenServer(port=first.port).start()


def test_streams_ticks_when_not_told_the_movement() -> None:
    buf = io.StringIO()
    out = RosOutput(dry_run=True, stream=buf)
    out.on_start({"control_hz": 30.0, "has_kinetic": True})
    for k in range(3):
        out.on_joints(k / 30, np.array([0.1 * k, 0.0, 0.1]), np.zeros(3))
    out.on_stop(0.1, "finished")
    lines = [json.loads(x) for x in buf.getvalue().splitlines()]
    assert len(lines) == 7  # 3 ticks × (head, eyelids) + summary
    head = [g for g in lines[:-1] if g["action"] == HEAD_ACTION]
    assert [g["trajectory"]["points"][0]["positions"][0] for g in head] == pytest.approx(
        [0, 0.1, 0.2]
    )
    assert head[0]["trajectory"]["points"][0]["time_from_start"] == pytest.approx(1 / 30)
    out.on_joints(1.0, np.zeros(3), np.zeros(3))  # after the stop: nothing more
    assert len(buf.getvalue().splitlines()) == 7
