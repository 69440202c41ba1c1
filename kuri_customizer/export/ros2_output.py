"""Drive a Kuri (or the simulated one, ``robot serve --ros2``) over ROS 2 from the signal player.

    out = Ros2Output(namespace="kuri")          # loopback-only middleware by default
    out.set_signal(visual=v, auditory=a, kinetic=k)
    out.wait_for_subscribers(10.0)              # the first trajectory is never lost
    player.add_output(out)

What is published (topic names relative to ``namespace``; see :data:`DEFAULT_TOPICS`):

- ``head_controller/joint_trajectory`` (``head_1_joint``, ``head_2_joint``) and
  ``eyelids_controller/joint_trajectory`` (``eyelids_joint``): one
  ``trajectory_msgs/JointTrajectory`` per controller and cycle — the topic a ros2_control
  ``joint_trajectory_controller`` named ``head_controller`` / ``eyelids_controller`` accepts.
  ``header.stamp`` is the wall-clock time of the cycle's start on the player's clock, so the
  movement, the frames and the sound share one time axis; points are the bundle's own samples
  (:func:`kuri_customizer.export.ros_output.build_goals`: clipped to the working ranges,
  velocities clipped to the limits). Reliable, transient-local, depth 1.
- ``chest_screen/image`` (``sensor_msgs/Image``, ``rgb8``): every screen frame the player shows,
  at the animation's rate, stamped with its time.
- ``chest_light/color`` (``std_msgs/ColorRGBA``): the frame's mean colour, an approximation for
  the chest light.
- ``sound/start`` (``std_msgs/Header``): the sound's start, stamped; ``frame_id`` is
  ``requested`` when the player starts it, or the sink's name (``SpeakerOutput``) when a local
  speaker reports its real start. The sound itself plays through the robot-side speaker output.

Loopback only by default: :func:`apply_loopback` (called by :class:`Ros2Output` and the
simulated Kuri unless ``network="environment"``) loads the Fast DDS profile shipped with the
package (``robot/ros2_loopback.xml``: one UDPv4 transport restricted to 127.0.0.1, no built-in
transports, no multicast, initial peer 127.0.0.1).
"""

from __future__ import annotations

import time
from dataclasses import fields
from typing import Any

import numpy as np

from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.export.ros_output import build_goals, chest_light_colors
from kuri_customizer.library.records import AuditoryData, KineticData, VisualData
from kuri_customizer.robot.ros2_middleware import (
    DEFAULT_TOPICS,
    EYELIDS_JOINTS,
    HEAD_JOINTS,
    LOOPBACK_PROFILE,
    NETWORKS,
    RMW,
    ROS2_EXTRA_HINT,
    Ros2Node,
    Ros2Topics,
    apply_loopback,
    import_ros2,
    loopback_environment,
    process_sockets,
    stamp,
    stamp_seconds,
)
from kuri_customizer.robot.trajectory import feasibility, resample, velocity_limited

__all__ = [
    "DEFAULT_TOPICS",
    "LOOPBACK_PROFILE",
    "NETWORKS",
    "RMW",
    "ROS2_EXTRA_HINT",
    "Ros2Node",
    "Ros2Output",
    "Ros2Topics",
    "apply_loopback",
    "color_message",
    "image_message",
    "import_ros2",
    "loopback_environment",
    "process_sockets",
    "stamp",
    "stamp_seconds",
    "stop_messages",
    "trajectory_messages",
    "within_limits",
]


# -- messages ------------------------------------------------------------------------------


def within_limits(kinetic: KineticData) -> KineticData:
    """The movement as a robot may be sent it: unchanged when no straight segment between its
    samples is faster than Kuri's limits (positions are clipped to the ranges later); otherwise
    its velocity-limited reference at the control ticks (30 Hz, what the simulated head
    executes), whose every segment is within the limits.
    """

    if not feasibility(kinetic).speed_violation.any():
        return kinetic
    times, commanded = resample(kinetic)
    ref = velocity_limited(times, commanded)
    return KineticData(trajectory=ref, rate=1.0 / float(times[1] - times[0]), times=times)


def trajectory_messages(
    ros: Any, kinetic: KineticData, start_wall_s: float, *, lead_in_s: float = 0.0
) -> list[tuple[str, Any]]:
    """``[("head", msg), ("eyelids", msg)]``: the movement as two ``JointTrajectory``.

    The points are the bundle's own samples, or, for a movement over the speed limits, its
    velocity-limited reference (:func:`within_limits`). Point i is due ``lead_in_s + (t_i -
    t_0)`` after ``header.stamp = start_wall_s`` (the first at least 1 ms in); positions clipped
    to the working ranges, velocities to the limits.
    """
    out = []
    goals = build_goals(within_limits(kinetic), lead_in_s=lead_in_s)
    for key, goal in zip(("head", "eyelids"), goals, strict=True):
        msg = ros.JointTrajectory()
        msg.header.stamp = stamp(ros, start_wall_s)
        msg.joint_names = list(goal["trajectory"]["joint_names"])
        points = []
        for p in goal["trajectory"]["points"]:
            ns = int(round(p["time_from_start"] * 1e9))
            points.append(
                ros.JointTrajectoryPoint(
                    positions=p["positions"],
                    velocities=p["velocities"],
                    time_from_start=ros.Duration(
                        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
                    ),
                )
            )
        msg.points = points
        out.append((key, msg))
    return out


def stop_messages(ros: Any, wall_s: float) -> list[tuple[str, Any]]:
    """Empty trajectories (``joint_trajectory_controller``'s "stop here") for both controllers."""
    out = []
    for key, names in (("head", HEAD_JOINTS), ("eyelids", EYELIDS_JOINTS)):
        msg = ros.JointTrajectory()
        msg.header.stamp = stamp(ros, wall_s)
        msg.joint_names = list(names)
        out.append((key, msg))
    return out


def image_message(ros: Any, frame: np.ndarray, wall_s: float, index: int) -> Any:
    """``sensor_msgs/Image`` (``rgb8``, ``frame_id`` ``chest_screen``) of frame ``index``,
    (H, W, 3) uint8, stamped ``wall_s``."""
    arr = np.ascontiguousarray(frame, dtype=np.uint8)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ValidationError(f"visual: frame of shape {arr.shape}; expected (H, W, 3)")
    msg = ros.Image()
    msg.header.stamp = stamp(ros, wall_s)
    msg.header.frame_id = "chest_screen"
    msg.height, msg.width = int(arr.shape[0]), int(arr.shape[1])
    msg.encoding = "rgb8"
    msg.is_bigendian = 0
    msg.step = 3 * msg.width
    msg.data = arr.tobytes()
    return msg


def color_message(ros: Any, rgb: Any) -> Any:
    """``std_msgs/ColorRGBA`` (0..1) of an RGB uint8 triple."""
    r, g, b = (float(c) / 255.0 for c in rgb)
    return ros.ColorRGBA(r=r, g=g, b=b, a=1.0)


# -- the player output ---------------------------------------------------------------------


class Ros2Output:
    """A :class:`~kuri_customizer.robot.outputs.PlayerOutput` that publishes a playback on
    ROS 2: the movement as JointTrajectory per controller and cycle, the screen frames as
    Images, the chest light as ColorRGBA and the sound's start as a stamped Header."""

    def __init__(
        self,
        *,
        namespace: str = "",
        topics: Ros2Topics = DEFAULT_TOPICS,
        domain_id: int | None = None,
        network: str = "loopback",
        lead_in_s: float = 0.0,
        chest_light: bool = True,
    ) -> None:
        """Create the node and its publishers.

        Raises:
            KuriError: the ``ros2`` extra is missing, or the middleware cannot start.
        """
        if not (lead_in_s >= 0):
            raise ValidationError(f"lead_in_s: {lead_in_s} must be >= 0")
        self.topics = topics
        self.lead_in_s = float(lead_in_s)
        self.chest_light = chest_light
        self._ros2 = Ros2Node(
            "kuri_signal_player", namespace=namespace, domain_id=domain_id, network=network
        )
        self.ros = self._ros2.ros
        node = self._ros2.node
        latched = self._ros2.qos(latched=True, depth=1)
        self._pub = {
            "head": node.create_publisher(self.ros.JointTrajectory, topics.head, latched),
            "eyelids": node.create_publisher(self.ros.JointTrajectory, topics.eyelids, latched),
            "image": node.create_publisher(self.ros.Image, topics.image, self._ros2.qos()),
            "chest_light": node.create_publisher(
                self.ros.ColorRGBA, topics.chest_light, self._ros2.qos()
            ),
            "sound_start": node.create_publisher(self.ros.Header, topics.sound_start, latched),
        }
        self._kinetic: KineticData | None = None
        self._trajectories: list[tuple[str, Any]] = []
        self._colors: np.ndarray | None = None
        self._wall0 = time.time()
        self._duration = 0.0
        self._loop = False
        self._cycles: int | None = None
        self._next_cycle = 1
        self.counts = {"trajectories": 0, "images": 0, "chest_light": 0, "sound_starts": 0}
        self.trajectory_stamps: list[float] = []

    @property
    def node(self) -> Any:
        """The rclpy node."""
        return self._ros2.node

    def resolved_topics(self) -> dict[str, str]:
        """Every topic's full name."""
        return {
            f.name: self._ros2.resolve(getattr(self.topics, f.name)) for f in fields(self.topics)
        }

    def set_signal(
        self,
        *,
        visual: VisualData | None = None,
        auditory: AuditoryData | None = None,
        kinetic: KineticData | None = None,
    ) -> None:
        """What the next playback plays (the player hands outputs only ticks)."""
        self._kinetic = kinetic
        self._colors = chest_light_colors(visual.frames) if visual is not None else None
        # Built now, stamped at each cycle's start: on_start then only stamps and publishes.
        self._trajectories = (
            trajectory_messages(self.ros, kinetic, 0.0, lead_in_s=self.lead_in_s)
            if kinetic is not None
            else []
        )

    def wait_for_subscribers(self, timeout_s: float = 10.0, *, keys: tuple[str, ...] = ()) -> None:
        """Block until the trajectory topics (or ``keys``) each have a matched subscriber.

        Raises:
            KuriError: none matched within ``timeout_s`` (the message names the topics).
        """
        keys = keys or (("head", "eyelids") if self._kinetic is not None else ("image",))
        deadline = time.monotonic() + float(timeout_s)
        while True:
            missing = [k for k in keys if self._pub[k].get_subscription_count() < 1]
            if not missing:
                return
            if time.monotonic() >= deadline:
                names = ", ".join(self._ros2.resolve(getattr(self.topics, k)) for k in missing)
                raise KuriError(
                    f"ros2: no subscriber on {names} after {timeout_s:g} s (is the robot, or "
                    "`kuri-customizer robot serve --ros2`, running on the same ROS_DOMAIN_ID?)"
                )
            time.sleep(0.02)

    # -- PlayerOutput ----------------------------------------------------------------------

    def _wall(self, t: float) -> float:
        return self._wall0 + float(t)

    def on_start(self, info: dict) -> None:
        """Publish the first cycle's trajectories, stamped at the playback's start."""
        origin = info.get("clock_origin") if isinstance(info, dict) else None
        now_wall, now_perf = time.time(), time.perf_counter()
        self._wall0 = now_wall - (now_perf - origin) if isinstance(origin, float) else now_wall
        self._duration = float(info.get("duration_s", 0.0)) if isinstance(info, dict) else 0.0
        self._loop = bool(info.get("loop", False)) if isinstance(info, dict) else False
        cycles = info.get("cycles") if isinstance(info, dict) else None
        # With a known number of cycles the last one's final tick starts no new cycle.
        self._cycles = cycles if isinstance(cycles, int) and cycles > 0 else None
        kinetic = info.get("kinetic_data") if isinstance(info, dict) else None
        if isinstance(kinetic, KineticData) and kinetic is not self._kinetic:
            self._kinetic = kinetic
            self._trajectories = trajectory_messages(
                self.ros, kinetic, 0.0, lead_in_s=self.lead_in_s
            )
        self._next_cycle = 1
        self._send_cycle(0)

    def _send_cycle(self, cycle: int) -> None:
        if not self._trajectories:
            return
        start = self._wall(cycle * self._duration)
        for key, msg in self._trajectories:
            msg.header.stamp = stamp(self.ros, start)
            self._pub[key].publish(msg)
        self.counts["trajectories"] += 1
        self.trajectory_stamps.append(start)

    def on_joints(self, t: float, commanded: np.ndarray, executed: np.ndarray) -> None:
        """Looping: at each new cycle's first tick, publish that cycle's trajectories (up to
        ``info["cycles"]`` when the playback said how many)."""
        more = self._cycles is None or self._next_cycle < self._cycles
        if (
            self._loop
            and more
            and self._duration > 0
            and t >= self._next_cycle * self._duration - 1e-3
        ):
            self._send_cycle(self._next_cycle)
            self._next_cycle += 1

    def on_frame(self, t: float, index: int, frame: np.ndarray) -> None:
        """Publish the frame and (when on) its mean colour for the chest light."""
        self._pub["image"].publish(image_message(self.ros, frame, self._wall(t), index))
        self.counts["images"] += 1
        if not self.chest_light:
            return
        if self._colors is not None and 0 <= index < len(self._colors):
            rgb = self._colors[index]
        else:
            rgb = chest_light_colors(np.asarray(frame)[None])[0]
        self._pub["chest_light"].publish(color_message(self.ros, rgb))
        self.counts["chest_light"] += 1

    def on_sound(self, t: float, sound: AuditoryData) -> float | None:
        """Stamp the sound's start (``frame_id`` ``requested``); the speaker output plays it."""
        self._publish_sound(t, "requested")
        return None

    def on_sound_started(self, t: float, sink: str) -> None:
        """A local sink reported the sound's real start: stamp that too (``frame_id`` = sink)."""
        self._publish_sound(t, sink)

    def _publish_sound(self, t: float, frame_id: str) -> None:
        msg = self.ros.Header()
        msg.stamp = stamp(self.ros, self._wall(t))
        msg.frame_id = frame_id
        self._pub["sound_start"].publish(msg)
        self.counts["sound_starts"] += 1

    def on_stop(self, t: float, reason: str) -> None:
        """Stopped early: empty trajectories stop both controllers where they are."""
        if reason != "finished" and self._kinetic is not None:
            for key, msg in stop_messages(self.ros, time.time()):
                self._pub[key].publish(msg)

    def linger(self, seconds: float = 0.5) -> None:
        """Keep the node alive a little so reliable messages still in flight are delivered."""
        time.sleep(max(0.0, float(seconds)))

    def close(self) -> None:
        """Destroy the node (idempotent)."""
        self._ros2.close()
