"""The exported bundle through real ROS 2 middleware onto the simulated Kuri: ``robot serve
--ros2`` and ``play --output ros2`` as two processes, loopback only (every socket checked)."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ros2_support import (
    ENV_KEYS,
    REPO,
    JointStateListener,
    Proc,
    kuri,
    non_loopback_sockets,
    private_domain,
    ros2_env,
)

from kuri_customizer.export.bundle import load_bundle_signal
from kuri_customizer.robot.trajectory import resample, velocity_limited

pytest.importorskip("rclpy", reason="the ros2 extra is not installed")
pytestmark = pytest.mark.slow


@pytest.fixture
def domain(monkeypatch: pytest.MonkeyPatch) -> int:
    """A private domain; this process's ROS variables are restored after the test."""
    for key in ENV_KEYS:
        monkeypatch.setenv(key, "")  # recorded: undone (restored or removed) after the test
        monkeypatch.delenv(key)
    return private_domain()


def _serve(domain: int, tmp_path: Path, *extra: str) -> Proc:
    serve = Proc(
        kuri("robot", "serve", "--ros2", "--json", "--duration", "120", *extra),
        ros2_env(domain),
        tmp_path,
        "serve",
    )
    serve.wait_for_stderr("serving the simulated Kuri", 60)
    return serve


def test_served_robot_follows_the_bundle(bundle: Path, tmp_path: Path, domain: int) -> None:
    serve = _serve(domain, tmp_path)
    listener = None
    play = None
    try:
        listener = JointStateListener(domain)
        listener.wait_for_states(10, 30)  # the robot is up and its joint states reach us
        play = Proc(
            kuri(
                "play",
                "--config",
                str(bundle),
                "--signal",
                "idle",
                "--output",
                "ros2",
                "--json",
                "--record",
                str(tmp_path / "run.npz"),
            ),
            ros2_env(domain),
            tmp_path,
            "play",
        )
        # While all three talk: every inet socket of every process is UDP on 127.0.0.1.
        deadline = time.monotonic() + 60
        while not listener.trajectory_stamps:
            assert play.proc.poll() is None or play.proc.returncode == 0, play.stderr()[-2000:]
            assert time.monotonic() < deadline, "no trajectory reached the listener in 60 s"
            time.sleep(0.05)
        pids = [serve.pid, play.pid, os.getpid()]
        assert non_loopback_sockets(pids) == []
        assert play.wait(60) == 0, play.stderr()[-2000:]
        played = json.loads(play.stdout())
        assert serve.terminate() == 0, serve.stderr()[-2000:]
        served = json.loads(serve.stdout())
        t, _recv, q = listener.arrays()
        start = listener.trajectory_stamps[0]
    finally:
        if listener is not None:
            listener.close()
        if play is not None:
            play.close()
        serve.close()

    # The movement as the robot can execute it (speed limits), on the trajectory's time axis.
    _v, _a, kinetic = load_bundle_signal(bundle, "idle")
    assert kinetic is not None
    kin_t, kin_q = resample(kinetic)
    ref = velocity_limited(kin_t, kin_q)
    inside = (t >= start) & (t <= start + kin_t[-1])
    assert inside.sum() >= 0.9 * len(kin_t), f"{inside.sum()} joint states during the movement"
    rel = t[inside] - start
    expected = np.column_stack([np.interp(rel, kin_t, ref[:, j]) for j in range(3)])
    rms = np.sqrt(np.mean((q[inside] - expected) ** 2, axis=0))
    assert np.all(rms <= 0.1), f"RMS per joint {rms}"
    assert np.ptp(q[inside, 0]) > 0.3  # the head really moved (pan amplitude 0.3 rad)

    # The other modalities arrived too, all of them (reliable), at the animation's rate.
    assert served["trajectories"] == 2  # head + eyelids
    assert played["ros2"]["published"]["images"] == played["frames"] == served["images"]
    assert served["image_size"] == [16, 16, "rgb8"]
    assert served["chest_light"] == served["images"]
    assert served["sound_starts"] == 1
    assert served["image_rate_hz"] == pytest.approx(15.0, rel=0.1)  # max(8 fps, 15) updates/s
    assert served["joint_state_rate_hz"] == pytest.approx(30.0, rel=0.1)
    assert len(served["sound_to_first_tick_s"]) == 1
    assert abs(served["sound_to_first_tick_s"][0]) < 0.1


def test_namespace_and_loop(bundle: Path, tmp_path: Path, domain: int) -> None:
    serve = _serve(domain, tmp_path, "--namespace", "kuri")
    try:
        play = Proc(
            kuri(
                "play",
                "--config",
                str(bundle),
                "--signal",
                "has_item",
                "--output",
                "ros2",
                "--namespace",
                "kuri",
                "--loop",
                "--cycles",
                "2",
                "--json",
            ),
            ros2_env(domain),
            tmp_path,
            "play",
        )
        assert play.wait(60) == 0, play.stderr()[-2000:]
        played = json.loads(play.stdout())
        assert serve.terminate() == 0
        served = json.loads(serve.stdout())
    finally:
        serve.close()
    assert played["ros2"]["topics"]["head"] == "/kuri/head_controller/joint_trajectory"
    assert served["topics"]["joint_states"] == "/kuri/joint_states"
    assert played["ros2"]["published"]["trajectories"] == 2  # one per cycle
    assert served["trajectories"] == 4  # two cycles × (head + eyelids)
    assert served["images"] == 0 and served["sound_starts"] == 0  # has_item: kinetic only


def test_state_loop_example_on_ros2(bundle: Path, tmp_path: Path, domain: int) -> None:
    import subprocess

    serve = _serve(domain, tmp_path)
    try:
        proc = subprocess.run(
            [sys.executable, str(REPO / "examples/08_deployment/01_state_loop.py"), str(bundle)]
            + ["--ros2"],
            input="has_item\n",
            capture_output=True,
            text=True,
            timeout=120,
            env=ros2_env(domain),
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert "playing idle" in proc.stderr and "playing has_item" in proc.stderr
        assert serve.terminate() == 0
        served = json.loads(serve.stdout())
    finally:
        serve.close()
    # idle (head + eyelids), its stop when has_item replaces it (two empty trajectories, which
    # the depth-1 "latest command" history may replace by has_item's before they are sent),
    # then has_item (head + eyelids).
    assert 4 <= served["trajectories"] <= 6


def test_ros2_node_example_plays_on_state_changes(
    bundle: Path, tmp_path: Path, domain: int
) -> None:
    from std_msgs.msg import String

    serve = _serve(domain, tmp_path)
    listener = None
    example = None
    try:
        listener = JointStateListener(domain)
        example = Proc(
            [sys.executable, str(REPO / "examples/08_deployment/03_ros2_node.py"), str(bundle)]
            + ["--duration", "60"],
            ros2_env(domain),
            tmp_path,
            "example",
        )
        example.wait_for_stderr("listening on /robot_state", 60)
        assert "playing idle" in example.stderr()
        publisher = listener.node.node.create_publisher(String, "robot_state", listener.node.qos())
        deadline = time.monotonic() + 30
        while publisher.get_subscription_count() < 1:
            assert time.monotonic() < deadline, "the example never subscribed to /robot_state"
            time.sleep(0.05)
        sent = time.time()
        publisher.publish(String(data="has_item"))
        example.wait_for_stderr("playing has_item", 30)
        deadline = time.monotonic() + 30
        while not any(s >= sent for s in listener.trajectory_stamps):
            assert time.monotonic() < deadline, "has_item's trajectory never reached the robot"
            time.sleep(0.05)
        assert example.terminate() == 0, example.stderr()[-2000:]
        assert serve.terminate() == 0
        served = json.loads(serve.stdout())
    finally:
        if listener is not None:
            listener.close()
        if example is not None:
            example.close()
        serve.close()
    assert served["trajectories"] >= 4  # idle and has_item, head + eyelids each


def test_serve_executes_like_a_trajectory_controller(domain: int) -> None:
    """In one process: a zero stamp starts on receipt, the last point holds, an empty
    trajectory stops the joint where it is; JointState carries what the simulation measures."""
    from kuri_customizer.robot.ros2_serve import SimulatedKuri

    sim = SimulatedKuri(domain_id=domain).start()
    listener = JointStateListener(domain)
    try:
        ros = listener.node.ros
        pub = listener.node.node.create_publisher(
            ros.JointTrajectory,
            "head_controller/joint_trajectory",
            listener.node.qos(latched=True, depth=1),
        )
        listener.wait_for_states(5, 30)

        def send(points: list[tuple[float, float]]) -> None:
            msg = ros.JointTrajectory()  # header.stamp 0: start on receipt
            msg.joint_names = ["head_1_joint", "head_2_joint"]
            msg.points = [
                ros.JointTrajectoryPoint(
                    positions=[pan, 0.0],
                    velocities=[0.0, 0.0],
                    time_from_start=ros.Duration(sec=int(t), nanosec=int((t % 1) * 1e9)),
                )
                for t, pan in points
            ]
            pub.publish(msg)

        def pan_now() -> float:
            return float(listener.arrays()[2][-1, 0])

        send([(0.5, 0.4)])  # 0.4 rad in 0.5 s: within 2 rad/s
        deadline = time.monotonic() + 10
        while abs(pan_now() - 0.4) > 0.01:
            assert time.monotonic() < deadline, f"pan {pan_now()} never reached 0.4"
            time.sleep(0.05)
        time.sleep(0.5)
        assert abs(pan_now() - 0.4) < 0.01  # holds after the last point
        send([(2.0, -0.4)])  # slowly back, then stopped half-way
        time.sleep(1.0)
        send([])
        time.sleep(0.3)
        stopped = pan_now()
        time.sleep(1.0)
        assert -0.3 < stopped < 0.3 and abs(pan_now() - stopped) < 0.01
        stats = sim.stats()
        assert stats["trajectories"] == 3 and stats["joint_state_rate_hz"] > 25
    finally:
        listener.close()
        sim.stop()
