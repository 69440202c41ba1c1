"""ROS 2 output: the loopback profile, topic names, the messages (real rclpy message classes),
the one-line error without the extra, and the CLI's checks."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from export_fakes import kinetic_data, visual_data
from ros2_support import REPO, kuri, private_domain, ros2_env

from kuri_customizer.errors import ValidationError
from kuri_customizer.export.ros2_output import (
    DEFAULT_TOPICS,
    LOOPBACK_PROFILE,
    ROS2_EXTRA_HINT,
    Ros2Topics,
    apply_loopback,
    loopback_environment,
    process_sockets,
)
from kuri_customizer.export.ros_output import build_goals
from kuri_customizer.library.records import JOINT_VELOCITY_LIMIT

NS = {"d": "http://www.eprosima.com"}


def test_loopback_profile_allows_only_127_0_0_1() -> None:
    root = ET.parse(LOOPBACK_PROFILE).getroot()
    transports = root.findall(".//d:transport_descriptor", NS)
    assert len(transports) == 1
    assert transports[0].findtext("d:type", namespaces=NS) == "UDPv4"
    allowed = [i.get("name") for i in transports[0].findall(".//d:allowlist/d:interface", NS)]
    assert allowed == ["127.0.0.1"]
    participant = root.find(".//d:participant", NS)
    assert participant is not None and participant.get("is_default_profile") == "true"
    assert participant.findtext(".//d:useBuiltinTransports", namespaces=NS) == "false"
    assert not root.findall(".//d:metatrafficMulticastLocatorList", NS)
    assert not root.findall(".//d:defaultMulticastLocatorList", NS)
    addresses = [a.text for a in root.findall(".//d:locator//d:address", NS)]
    assert addresses and set(addresses) == {"127.0.0.1"}
    peers = root.findall(".//d:initialPeersList/d:locator", NS)
    assert len(peers) == 1


def test_profile_is_package_data() -> None:
    text = (REPO / "pyproject.toml").read_text()
    assert '"**/*.xml"' in text  # the profile ships with a wheel, not only in a checkout
    assert LOOPBACK_PROFILE.parent == REPO / "kuri_customizer" / "robot"


def test_loopback_environment_and_apply(monkeypatch: pytest.MonkeyPatch) -> None:
    env = loopback_environment(42)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(LOOPBACK_PROFILE)
    assert env["ROS_DOMAIN_ID"] == "42"
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", "/elsewhere.xml")
    monkeypatch.setenv("ROS_STATIC_PEERS", "192.0.2.99")
    for key in ("FASTDDS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID"):
        monkeypatch.setenv(key, "x")
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_other")
    apply_loopback(7)
    assert os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] == str(LOOPBACK_PROFILE)
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in os.environ
    assert "ROS_STATIC_PEERS" not in os.environ
    # rmw_fastrtps adds an unrestricted UDP transport for LOCALHOST; the profile restricts.
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert os.environ["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert os.environ["ROS_DOMAIN_ID"] == "7"
    with pytest.raises(ValidationError, match="ROS_DOMAIN_ID 300"):
        apply_loopback(300)


def test_topic_overrides() -> None:
    assert DEFAULT_TOPICS.head == "head_controller/joint_trajectory"
    assert DEFAULT_TOPICS.eyelids == "eyelids_controller/joint_trajectory"
    t = Ros2Topics.with_overrides(["head=/kuri/head_cmd", "joint_states=states"])
    assert t.head == "/kuri/head_cmd" and t.joint_states == "states"
    assert t.eyelids == DEFAULT_TOPICS.eyelids
    for bad in ("nose=/x", "head", "head=", "head=a b"):
        with pytest.raises(ValidationError, match="--topic"):
            Ros2Topics.with_overrides([bad])


def test_process_sockets_sees_a_bound_socket() -> None:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        assert ("udp", "127.0.0.1", port) in process_sockets(os.getpid())
    assert ("udp", "127.0.0.1", port) not in process_sockets(os.getpid())


def _ros() -> object:
    pytest.importorskip("rclpy", reason="the ros2 extra is not installed")
    from kuri_customizer.export.ros2_output import import_ros2

    return import_ros2()


def _times(msg: object) -> np.ndarray:
    return np.array(
        [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]  # type: ignore[attr-defined]
    )


def test_trajectory_messages_keep_the_movements_own_samples() -> None:
    from kuri_customizer.export.ros2_output import stamp_seconds, trajectory_messages

    ros = _ros()
    kin = kinetic_data(2)  # within the limits
    msgs = trajectory_messages(ros, kin, 1_800_000_000.25)
    assert [k for k, _ in msgs] == ["head", "eyelids"]
    head, lids = msgs[0][1], msgs[1][1]
    assert list(head.joint_names) == ["head_1_joint", "head_2_joint"]
    assert list(lids.joint_names) == ["eyelids_joint"]
    assert stamp_seconds(head.header.stamp) == pytest.approx(1_800_000_000.25, abs=1e-6)
    tfs = _times(head)
    assert tfs[0] == pytest.approx(1e-3)  # due 1 ms in, never "now"
    np.testing.assert_allclose(tfs[1:] - tfs[0], kin.t[1:] - kin.t[0], atol=1e-6)
    goals = build_goals(kin, lead_in_s=0.0)
    np.testing.assert_allclose(
        [list(p.positions) for p in head.points],
        [p["positions"] for p in goals[0]["trajectory"]["points"]],
    )
    np.testing.assert_allclose(
        [p.positions[0] for p in lids.points], kin.trajectory[:, 2], atol=1e-6
    )


def test_a_movement_over_the_limits_goes_out_within_them() -> None:
    from kuri_customizer.export.ros2_output import trajectory_messages
    from kuri_customizer.robot.trajectory import feasibility, resample, velocity_limited

    ros = _ros()
    kin = kinetic_data(1, fast=True)
    assert feasibility(kin).speed_violation[0]  # pan over 2 rad/s
    (_, head), (_, lids) = trajectory_messages(ros, kin, 0.0)
    for msg, cols in ((head, [0, 1]), (lids, [2])):
        t = _times(msg)
        q = np.array([list(p.positions) for p in msg.points])
        speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
        assert np.all(speed <= JOINT_VELOCITY_LIMIT[cols] + 1e-3)
        assert t[-1] == pytest.approx(kin.t[-1] - kin.t[0], abs=2e-3)  # same duration
        vel = np.array([list(p.velocities) for p in msg.points])
        assert np.all(np.abs(vel) <= JOINT_VELOCITY_LIMIT[cols] + 1e-9)
    times, cmd = resample(kin)
    np.testing.assert_allclose(
        [list(p.positions) for p in head.points], velocity_limited(times, cmd)[:, :2], atol=1e-6
    )


def test_image_and_color_messages() -> None:
    from kuri_customizer.export.ros2_output import color_message, image_message

    ros = _ros()
    vis = visual_data(2, size=12)
    frame = vis.frames[1]
    msg = image_message(ros, frame, 5.5, 1)
    assert (msg.height, msg.width, msg.encoding, msg.step) == (12, 12, "rgb8", 36)
    np.testing.assert_array_equal(
        np.frombuffer(bytes(msg.data), np.uint8).reshape(12, 12, 3), frame
    )
    c = color_message(ros, [255, 0, 51])
    assert (c.r, c.g, c.b, c.a) == pytest.approx((1.0, 0.0, 0.2, 1.0))
    with pytest.raises(ValidationError, match="frame of shape"):
        image_message(ros, np.zeros((4, 4)), 0.0, 0)


HIDE_ROS2 = """
import sys
class _Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("rclpy", "sensor_msgs", "std_msgs", "trajectory_msgs"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _Hide())
from kuri_customizer.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("command", ["play", "serve"])
def test_without_the_extra_one_error_line(bundle: Path, command: str) -> None:
    args = (
        ["play", "--config", str(bundle), "--signal", "idle", "--output", "ros2"]
        if command == "play"
        else ["robot", "serve", "--ros2"]
    )
    proc = subprocess.run(
        [sys.executable, "-c", HIDE_ROS2, *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=ros2_env(private_domain()),
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ") and "kuri-customizer[ros2]" in lines[0]
    assert ROS2_EXTRA_HINT.split(":")[0] in lines[0] and "(missing: rclpy)" in lines[0]


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        kuri(*args),
        capture_output=True,
        text=True,
        timeout=120,
        env=ros2_env(private_domain()),
    )


@pytest.mark.slow
def test_cli_checks_ros2_options(bundle: Path) -> None:
    cfg = ["--config", str(bundle), "--signal", "idle"]
    proc = _cli("play", *cfg, "--namespace", "kuri")
    assert proc.returncode == 2 and "only with --output ros2" in proc.stderr
    proc = _cli("play", *cfg, "--output", "ros3")
    assert proc.returncode == 2 and "expected ros or ros2" in proc.stderr
    proc = _cli("play", *cfg, "--output", "ros2", "--topic", "nose=x")
    assert proc.returncode == 2 and "--topic 'nose=x'" in proc.stderr
    proc = _cli("play", *cfg, "--output", "ros2", "--fast")
    assert proc.returncode == 2 and "drop --fast" in proc.stderr
    proc = _cli("robot", "serve")
    assert proc.returncode == 2 and "give --ros2" in proc.stderr
    proc = _cli("robot", "serve", "--ros2", "--namespace", "bad name")
    assert proc.returncode == 2 and "--namespace 'bad name'" in proc.stderr
    proc = _cli("robot", "serve", "--ros2", "--ros2-network", "lan")
    assert proc.returncode == 2 and "--ros2-network 'lan'" in proc.stderr


@pytest.mark.slow
def test_play_without_a_robot_fails_in_one_line(bundle: Path) -> None:
    pytest.importorskip("rclpy", reason="the ros2 extra is not installed")
    proc = _cli(
        "play", "--config", str(bundle), "--signal", "idle", "--output", "ros2", "--wait", "1"
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert lines == [
        "error: ros2: no subscriber on /head_controller/joint_trajectory, "
        "/eyelids_controller/joint_trajectory after 1 s (is the robot, or `kuri-customizer "
        "robot serve --ros2`, running on the same ROS_DOMAIN_ID?)"
    ]
