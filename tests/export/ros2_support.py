"""Helpers of the ROS 2 tests: private domains, loopback-only processes, a JointState listener.

Every process these helpers start gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, the shipped
Fast DDS profile (127.0.0.1 only) and a ``ROS_DOMAIN_ID`` of its own test; every wait is bounded
and fails with what it waited for.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.export.ros2_output import (
    Ros2Node,
    loopback_environment,
    process_sockets,
    stamp_seconds,
)

REPO = Path(__file__).resolve().parents[2]
ENV_KEYS = (
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "FASTDDS_DEFAULT_PROFILES_FILE",
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    "ROS_STATIC_PEERS",
    "RMW_IMPLEMENTATION",
    "ROS_DOMAIN_ID",
)
_counter = itertools.count()


def private_domain() -> int:
    """A ROS_DOMAIN_ID for one test: differs between the tests of a run and between runs."""
    return 30 + (os.getpid() * 7 + next(_counter)) % 190


def ros2_env(domain: int) -> dict[str, str]:
    """The environment of a loopback-only subprocess on ``domain``."""
    env = {k: v for k, v in os.environ.items() if k not in ENV_KEYS}
    env.update(loopback_environment(domain))
    env["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
    env["PYTHONPATH"] = str(REPO)
    env["OMP_NUM_THREADS"] = "1"
    return env


class Proc:
    """A subprocess with stdout / stderr in files (no pipe can fill up and block it)."""

    def __init__(self, args: list[str], env: dict[str, str], logs: Path, name: str) -> None:
        self.name = name
        self.out_path = logs / f"{name}.out"
        self.err_path = logs / f"{name}.err"
        self._out = self.out_path.open("w")
        self._err = self.err_path.open("w")
        self.proc = subprocess.Popen(
            args, env=env, stdout=self._out, stderr=self._err, stdin=subprocess.DEVNULL
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def stdout(self) -> str:
        self._out.flush()
        return self.out_path.read_text()

    def stderr(self) -> str:
        self._err.flush()
        return self.err_path.read_text()

    def wait_for_stderr(self, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while text not in self.stderr():
            if self.proc.poll() is not None:
                raise AssertionError(
                    f"{self.name} exited ({self.proc.returncode}) before printing {text!r}: "
                    f"{self.stderr()[-2000:]}"
                )
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"{self.name} did not print {text!r} within {timeout_s} s: {self.stderr()[-2000:]}"
                )
            time.sleep(0.05)

    def wait(self, timeout_s: float) -> int:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
            raise AssertionError(
                f"{self.name} still running after {timeout_s} s: {self.stderr()[-2000:]}"
            ) from None

    def terminate(self, timeout_s: float = 20.0) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
        return self.wait(timeout_s)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)
        self._out.close()
        self._err.close()


def kuri(*args: str) -> list[str]:
    """The command line of ``kuri-customizer ARGS`` with this interpreter."""
    return [sys.executable, "-m", "kuri_customizer", *args]


def non_loopback_sockets(pids: list[int]) -> list[tuple[int, str, str, int]]:
    """Every inet socket of ``pids`` that is not bound to 127.0.0.1 (empty when all are)."""
    bad = []
    for pid in pids:
        for proto, addr, port in process_sockets(pid):
            if proto != "udp" or addr != "127.0.0.1":
                bad.append((pid, proto, addr, port))
    return bad


class JointStateListener:
    """Records /joint_states (stamp, positions) and the head trajectories' stamps, in this
    process, on a private domain (loopback profile)."""

    def __init__(self, domain: int, *, namespace: str = "") -> None:
        self.node = Ros2Node("kuri_test_listener", namespace=namespace, domain_id=domain, spin=True)
        ros = self.node.ros
        self._lock = threading.Lock()
        self.states: list[tuple[float, float, list[float]]] = []  # (stamp, received, positions)
        self.trajectory_stamps: list[float] = []
        self.node.node.create_subscription(
            ros.JointState, "joint_states", self._on_state, self.node.qos()
        )
        self.node.node.create_subscription(
            ros.JointTrajectory,
            "head_controller/joint_trajectory",
            self._on_trajectory,
            self.node.qos(latched=True, depth=1),
        )

    def _on_state(self, msg: Any) -> None:
        with self._lock:
            self.states.append((stamp_seconds(msg.header.stamp), time.time(), list(msg.position)))

    def _on_trajectory(self, msg: Any) -> None:
        with self._lock:
            self.trajectory_stamps.append(stamp_seconds(msg.header.stamp))

    def wait_for_states(self, n: int, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while len(self.states) < n:
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"/joint_states: {len(self.states)} messages within {timeout_s} s, expected {n}"
                )
            time.sleep(0.05)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(stamps (K,), received (K,), positions (K, 3))."""
        with self._lock:
            rows = list(self.states)
        t = np.array([r[0] for r in rows])
        recv = np.array([r[1] for r in rows])
        q = np.array([r[2] for r in rows]).reshape(-1, 3)
        return t, recv, q

    def close(self) -> None:
        self.node.close()
