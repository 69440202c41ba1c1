"""A simulated Kuri on ROS 2: trajectories in, the app's MuJoCo head out, JointState at 30 Hz.

    kuri-customizer robot serve --ros2 [--namespace kuri] [--backend mujoco] [--duration 20]

    sim = SimulatedKuri(namespace="kuri").start()
    ...                                  # play --config BUNDLE --signal S --output ros2
    sim.stop(); sim.stats()

The node ``kuri_sim`` subscribes to the topics :class:`~kuri_customizer.export.ros2_output.
Ros2Output` publishes (:class:`~kuri_customizer.export.ros2_output.Ros2Topics`): the head and
eyelid controllers' ``trajectory_msgs/JointTrajectory`` (transient-local, so a trajectory sent
before this node matched still arrives), the chest screen's ``sensor_msgs/Image``, the chest
light's ``std_msgs/ColorRGBA`` and the sound's stamped start. It publishes
``sensor_msgs/JointState`` (``head_1_joint``, ``head_2_joint``, ``eyelids_joint``: position,
velocity) at 30 Hz on ``joint_states``.

Execution, as ``joint_trajectory_controller`` does it: a trajectory's points are due
``header.stamp + time_from_start`` (a zero stamp: on receipt); between points the target is
interpolated linearly (from the joint's current target to the first point); after the last it
holds; an empty trajectory stops the joint where it is. A new trajectory replaces the joint's
old one. The control loop re-phases its ticks onto a new trajectory's stamp (ticks at
``stamp + k/30``), so the served head runs the same sequence of targets and steps as the
in-process player (:class:`~kuri_customizer.robot.player.SignalPlayer`): at each tick the
backend is stepped to the tick's time toward the target due then, then the state is published.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.records import JOINT_NAMES, JOINT_NEUTRAL
from kuri_customizer.robot.backends import BACKENDS, make_backend
from kuri_customizer.robot.ros2_middleware import (
    DEFAULT_TOPICS,
    Ros2Node,
    Ros2Topics,
    stamp,
    stamp_seconds,
)
from kuri_customizer.robot.trajectory import CONTROL_HZ


class _JointPlan:
    """One joint's active trajectory: absolute due times (wall s) and positions."""

    def __init__(self, start_s: float, times: np.ndarray, positions: np.ndarray, hold: float):
        # From the joint's current target at the stamp to the first point, then point to point.
        self.t = np.concatenate([[start_s], start_s + times])
        self.q = np.concatenate([[hold], positions])

    def at(self, wall_s: float) -> float:
        return float(np.interp(wall_s, self.t, self.q))


class SimulatedKuri:
    """The ``robot serve --ros2`` node around a simulation backend.

    Args:
        backend: ``mujoco`` (default, as the app) or ``pybullet``.
        namespace, domain_id, network: see :class:`~kuri_customizer.export.ros2_output.Ros2Node`.
        topics: topic names (defaults: :data:`~kuri_customizer.export.ros2_output.DEFAULT_TOPICS`).
        rate_hz: JointState / control rate (30 Hz).
    """

    def __init__(
        self,
        *,
        backend: str = "mujoco",
        namespace: str = "",
        topics: Ros2Topics = DEFAULT_TOPICS,
        domain_id: int | None = None,
        network: str = "loopback",
        rate_hz: float = CONTROL_HZ,
    ) -> None:
        if not (rate_hz > 0 and np.isfinite(rate_hz)):
            raise ValidationError(f"rate_hz: expected a positive rate, got {rate_hz!r}")
        if str(backend).strip().lower() not in BACKENDS:  # before any node starts
            raise ValidationError(
                f"backend: unknown {backend!r}; expected one of {', '.join(BACKENDS)}"
            )
        self.rate_hz = float(rate_hz)
        self.topics = topics
        self._ros2 = Ros2Node(
            "kuri_sim", namespace=namespace, domain_id=domain_id, network=network, spin=True
        )
        try:
            self.backend = make_backend(backend)
            self.backend.reset()
        except BaseException:
            self._ros2.close()
            raise
        ros = self.ros = self._ros2.ros
        node = self._ros2.node
        self._lock = threading.Lock()
        self._plans: dict[str, _JointPlan | None] = dict.fromkeys(JOINT_NAMES)
        self._target = JOINT_NEUTRAL.astype(np.float64).copy()
        self._last_q = self._target.copy()
        self._rephase: float | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._sim_t = 0.0
        self._stats: dict[str, Any] = {
            "trajectories": 0,
            "trajectory_stamps": [],
            "image_t": [],
            "image_size": None,
            "chest_light": 0,
            "last_color": None,
            "sound_starts": [],
            "joint_states": 0,
            "tick_t": [],
        }
        latched = self._ros2.qos(latched=True, depth=1)
        for topic in (topics.head, topics.eyelids):
            node.create_subscription(ros.JointTrajectory, topic, self._on_trajectory, latched)
        node.create_subscription(ros.Image, topics.image, self._on_image, self._ros2.qos())
        node.create_subscription(
            ros.ColorRGBA, topics.chest_light, self._on_color, self._ros2.qos()
        )
        node.create_subscription(ros.Header, topics.sound_start, self._on_sound, latched)
        self._pub = node.create_publisher(ros.JointState, topics.joint_states, self._ros2.qos())

    # -- subscriptions (executor thread) ---------------------------------------------------

    def _on_trajectory(self, msg: Any) -> None:
        now = time.time()
        start = stamp_seconds(msg.header.stamp) or now
        names = list(msg.joint_names)
        with self._lock:
            self._stats["trajectories"] += 1
            self._stats["trajectory_stamps"].append(start)
            if not msg.points:  # empty trajectory: stop where the joint is (last measured)
                q = self._last_q
                for name in names:
                    if name in self._plans:
                        j = JOINT_NAMES.index(name)
                        self._plans[name] = None
                        self._target[j] = q[j]
                return
            times = np.array(
                [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]
            )
            for col, name in enumerate(names):
                if name not in self._plans:
                    continue
                j = JOINT_NAMES.index(name)
                pos = np.array([p.positions[col] for p in msg.points], dtype=np.float64)
                self._plans[name] = _JointPlan(start, times, pos, float(self._target[j]))
            self._rephase = start
        self._wake.set()

    def _on_image(self, msg: Any) -> None:
        with self._lock:
            self._stats["image_t"].append(time.time())
            self._stats["image_size"] = (int(msg.width), int(msg.height), str(msg.encoding))

    def _on_color(self, msg: Any) -> None:
        with self._lock:
            self._stats["chest_light"] += 1
            self._stats["last_color"] = [
                round(float(msg.r), 4),
                round(float(msg.g), 4),
                round(float(msg.b), 4),
            ]

    def _on_sound(self, msg: Any) -> None:
        with self._lock:
            self._stats["sound_starts"].append((stamp_seconds(msg.stamp), str(msg.frame_id)))

    # -- the control loop ------------------------------------------------------------------

    def start(self) -> SimulatedKuri:
        """Start the 30 Hz control loop (returns self)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="kuri-sim-control", daemon=True)
            self._thread.start()
        return self

    def _targets_at(self, wall_s: float) -> np.ndarray:
        for j, name in enumerate(JOINT_NAMES):
            plan = self._plans[name]
            if plan is not None:
                self._target[j] = plan.at(wall_s)
        return self._target.copy()

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        tick = time.time()
        self._sim_t = tick
        while not self._stop.is_set():
            with self._lock:
                rephase, self._rephase = self._rephase, None
            if rephase is not None:
                # Ticks on the new trajectory's grid, stamp + k·period, from the latest one
                # already due (run at once) and after the simulation's own time.
                k = max(0, int(np.floor((time.time() - rephase) / period)))
                tick = rephase + k * period
                while tick <= self._sim_t + 1e-4:
                    tick += period
            delay = tick - time.time()
            if delay > 0:
                woke = self._wake.wait(delay)  # a new trajectory (or stop) wakes it early
                self._wake.clear()
                if woke:
                    continue  # re-evaluate: stop, re-phase or the rest of the wait
            if self._stop.is_set():
                break
            with self._lock:
                if self._rephase is not None:
                    continue  # a newer trajectory arrived while waiting: re-phase first
                target = self._targets_at(tick)
            dt = tick - self._sim_t
            if dt > 1e-6:
                self.backend.set_targets(target)
                self.backend.step(dt)
                self._sim_t = tick
            self._publish(tick)
            tick += period

    def _publish(self, tick: float) -> None:
        msg = self.ros.JointState()
        msg.header.stamp = stamp(self.ros, tick)
        msg.name = list(JOINT_NAMES)
        q = self.backend.joint_positions()
        msg.position = [float(x) for x in q]
        msg.velocity = [float(x) for x in self.backend.joint_velocities()]
        self._pub.publish(msg)
        with self._lock:
            self._last_q = np.asarray(q, dtype=np.float64).copy()
            self._stats["joint_states"] += 1
            ticks = self._stats["tick_t"]
            ticks.append((tick, time.time()))
            if len(ticks) > 100_000:
                del ticks[:50_000]

    def resolved_topics(self) -> dict[str, str]:
        """Every topic's full name."""
        return {k: self._ros2.resolve(v) for k, v in vars(self.topics).items()}

    def stats(self) -> dict[str, Any]:
        """What the node received and sent: counts, rates and the sound-to-tick delays."""
        with self._lock:
            s = {k: (list(v) if isinstance(v, list) else v) for k, v in self._stats.items()}
        img = np.asarray(s.pop("image_t"), dtype=np.float64)
        ticks = np.asarray(s.pop("tick_t"), dtype=np.float64).reshape(-1, 2)
        s["images"] = len(img)
        s["image_rate_hz"] = _rate(img)
        s["joint_state_rate_hz"] = _rate(ticks[-300:, 1])
        delays = []
        starts = np.asarray(s["trajectory_stamps"], dtype=np.float64)
        for t_sound, sink in s["sound_starts"]:
            if sink != "requested" or not len(starts):
                continue
            # The movement started with the sound: the trajectory stamped nearest to it, and
            # the first tick executing it, as that tick was really published (signed seconds).
            start = starts[np.argmin(np.abs(starts - t_sound))]
            after = ticks[ticks[:, 0] >= start - 1e-6]
            if abs(start - t_sound) < 0.5 and len(after):
                delays.append(float(after[0, 1] - t_sound))
        s["sound_to_first_tick_s"] = delays
        return s

    def stop(self) -> None:
        """Stop the loop, the node and the backend (idempotent)."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        self._ros2.close()
        self.backend.close()


def _rate(t: np.ndarray, gap_s: float = 1.0) -> float | None:
    """Messages per second over the last burst of arrival times (a pause of more than
    ``gap_s`` starts a new one); None for fewer than 3 messages."""
    t = np.asarray(t, dtype=np.float64)
    breaks = np.flatnonzero(np.diff(t) > gap_s)
    if len(breaks):
        t = t[breaks[-1] + 1 :]
    if len(t) < 3 or t[-1] <= t[0]:
        return None
    return float((len(t) - 1) / (t[-1] - t[0]))
