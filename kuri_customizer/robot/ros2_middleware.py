"""The ROS 2 middleware of the package: loopback-only participants, nodes, topic names.

    apply_loopback(domain_id=None)          # before the first node: 127.0.0.1 only
    node = Ros2Node("kuri_sim", namespace="kuri", spin=True)
    env = {**os.environ, **loopback_environment(42)}   # for a subprocess

Used by the player's ROS 2 output (:mod:`kuri_customizer.export.ros2_output`) and the simulated
Kuri (:mod:`kuri_customizer.robot.ros2_serve`). ``ros2_loopback.xml`` beside this module is
the Fast DDS profile: one UDPv4 transport restricted to 127.0.0.1, no built-in transports, no
multicast, initial peer 127.0.0.1. rclpy is imported only by :func:`import_ros2` (and so by
:class:`Ros2Node`): without the ``ros2`` extra the error names it.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, fields, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from kuri_customizer.errors import KuriError, ValidationError

ROS2_EXTRA_HINT = (
    "the ros2 output needs the ROS 2 Python packages: install the extra with "
    "`pip install 'kuri-customizer[ros2]'` (scripts/install.sh does)"
)
LOOPBACK_PROFILE = Path(__file__).with_name("ros2_loopback.xml")
"""The Fast DDS XML profile that keeps every socket on 127.0.0.1."""
RMW = "rmw_fastrtps_cpp"
NETWORKS = ("loopback", "environment")
HEAD_JOINTS = ("head_1_joint", "head_2_joint")
EYELIDS_JOINTS = ("eyelids_joint",)


@dataclass(frozen=True)
class Ros2Topics:
    """Topic names (relative names resolve under the node's namespace)."""

    head: str = "head_controller/joint_trajectory"
    eyelids: str = "eyelids_controller/joint_trajectory"
    image: str = "chest_screen/image"
    chest_light: str = "chest_light/color"
    sound_start: str = "sound/start"
    joint_states: str = "joint_states"

    @classmethod
    def with_overrides(cls, overrides: list[str] | None) -> Ros2Topics:
        """Defaults with ``KEY=NAME`` overrides (``head=/kuri/head_cmd``).

        Raises:
            ValidationError: an unknown key or an empty name.
        """
        keys = [f.name for f in fields(cls)]
        out = cls()
        for text in overrides or []:
            key, sep, name = str(text).partition("=")
            key, name = key.strip(), name.strip()
            if not sep or key not in keys or not name or any(c.isspace() for c in name):
                raise ValidationError(
                    f"--topic {text!r}: expected KEY=NAME with KEY one of {', '.join(keys)}"
                )
            out = replace(out, **{key: name})
        return out


DEFAULT_TOPICS = Ros2Topics()


# -- the middleware ------------------------------------------------------------------------


def loopback_environment(domain_id: int | None = None) -> dict[str, str]:
    """The environment variables of a loopback-only ROS 2 process (for a subprocess's ``env``).

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the shipped Fast DDS profile; the process
    applies them with :func:`apply_loopback` (see there for how the two combine).
    """
    env = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "FASTDDS_DEFAULT_PROFILES_FILE": str(LOOPBACK_PROFILE),
        "RMW_IMPLEMENTATION": RMW,
    }
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(_domain(domain_id))
    return env


def apply_loopback(domain_id: int | None = None) -> None:
    """Make this process's ROS 2 participants loopback-only (call before the first node).

    Points ``FASTDDS_DEFAULT_PROFILES_FILE`` at the shipped profile (and drops the deprecated
    ``FASTRTPS_DEFAULT_PROFILES_FILE`` and ``ROS_STATIC_PEERS``, which could widen it). rmw_fastrtps
    answers ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` by adding its own shared-memory and an
    *unrestricted* UDPv4 transport beside the profile's, which binds sockets on 0.0.0.0 and on
    every interface; so, with the profile in force, the range handed to rmw is
    ``SYSTEM_DEFAULT`` (rmw then leaves the profile's transports as they are) and the profile
    alone does the localhost restriction: initial peer 127.0.0.1, no multicast, every socket on
    127.0.0.1.

    Raises:
        KuriError: the profile file is missing from the install.
    """
    if not LOOPBACK_PROFILE.is_file():
        raise KuriError(f"{LOOPBACK_PROFILE}: the loopback Fast DDS profile is missing")
    os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = str(LOOPBACK_PROFILE)
    os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
    os.environ["RMW_IMPLEMENTATION"] = RMW
    if domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(_domain(domain_id))


def _domain(domain_id: int) -> int:
    if not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise ValidationError(f"ROS_DOMAIN_ID {domain_id!r}: expected an integer 0..232")
    return domain_id


def import_ros2() -> SimpleNamespace:
    """rclpy and the message classes this module uses.

    Raises:
        KuriError: the ``ros2`` extra is missing (the message names it).
    """
    try:
        import rclpy
        from builtin_interfaces.msg import Duration, Time
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image, JointState
        from std_msgs.msg import ColorRGBA, Header
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    except (ImportError, OSError) as exc:
        missing = getattr(exc, "name", None) or str(exc).split(":")[0]
        raise KuriError(f"{ROS2_EXTRA_HINT} (missing: {missing})") from None
    return SimpleNamespace(
        rclpy=rclpy,
        Executor=SingleThreadedExecutor,
        QoSProfile=QoSProfile,
        Reliability=ReliabilityPolicy,
        Durability=DurabilityPolicy,
        Time=Time,
        Duration=Duration,
        Image=Image,
        JointState=JointState,
        ColorRGBA=ColorRGBA,
        Header=Header,
        JointTrajectory=JointTrajectory,
        JointTrajectoryPoint=JointTrajectoryPoint,
    )


class Ros2Node:
    """One ROS 2 context, node and executor thread (private: closing it affects nothing else).

    Args:
        name: node name.
        namespace: node namespace (``""`` or ``kuri``; a leading ``/`` is added).
        domain_id: ROS domain (default: ``ROS_DOMAIN_ID`` or 0).
        network: ``loopback`` (default: :func:`apply_loopback`) or ``environment`` (the ROS
            environment variables as they are, for a robot on a real network).
        spin: run an executor thread (needed for subscriptions).
    """

    def __init__(
        self,
        name: str,
        *,
        namespace: str = "",
        domain_id: int | None = None,
        network: str = "loopback",
        spin: bool = False,
    ) -> None:
        if network not in NETWORKS:
            raise ValidationError(
                f"--ros2-network {network!r}: expected one of {', '.join(NETWORKS)}"
            )
        ns = namespace.strip()
        if ns and not all(part.isidentifier() for part in ns.strip("/").split("/")):
            raise ValidationError(
                f"--namespace {namespace!r}: expected names of letters, digits and _ joined by /"
            )
        self.ros = import_ros2()
        if network == "loopback":
            apply_loopback(domain_id)
        rclpy = self.ros.rclpy
        self.context = rclpy.Context()
        from rclpy.signals import SignalHandlerOptions

        try:
            # No rclpy signal handlers: Ctrl-C stays a KeyboardInterrupt that the CLI handles.
            rclpy.init(
                context=self.context,
                domain_id=domain_id,
                signal_handler_options=SignalHandlerOptions.NO,
            )
        except Exception as exc:  # the rmw library or the profile failed to load
            raise KuriError(f"ros2: cannot start the middleware: {exc}") from None
        self.node = rclpy.create_node(
            name, namespace="/" + ns.strip("/") if ns else "", context=self.context
        )
        self.namespace = self.node.get_namespace()
        self._executor = None
        self._thread: threading.Thread | None = None
        if spin:
            self._executor = self.ros.Executor(context=self.context)
            self._executor.add_node(self.node)
            self._thread = threading.Thread(target=self._spin, name=f"ros2-{name}", daemon=True)
            self._thread.start()

    def _spin(self) -> None:
        assert self._executor is not None
        try:
            while self.context.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:  # shutdown while spinning
            return

    def qos(self, *, latched: bool = False, depth: int = 10) -> Any:
        """Reliable QoS; ``latched``: transient-local (late subscribers get the last message)."""
        ros = self.ros
        return ros.QoSProfile(
            depth=depth,
            reliability=ros.Reliability.RELIABLE,
            durability=ros.Durability.TRANSIENT_LOCAL if latched else ros.Durability.VOLATILE,
        )

    def resolve(self, topic: str) -> str:
        """The full name of ``topic`` under this node's namespace."""
        if topic.startswith("/"):
            return topic
        return f"{self.namespace.rstrip('/')}/{topic}"

    def close(self) -> None:
        """Destroy the node and shut the context down (idempotent)."""
        if self.context.ok():
            try:
                self.node.destroy_node()
            finally:
                self.context.try_shutdown()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
            self._executor = None


# -- stamps ---------------------------------------------------------------------------------


def stamp(ros: Any, wall_s: float) -> Any:
    """``builtin_interfaces/Time`` of a wall-clock time (seconds since the epoch)."""
    ns = int(round(wall_s * 1e9))
    return ros.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_seconds(t: Any) -> float:
    """Seconds since the epoch of a ``builtin_interfaces/Time``."""
    return float(t.sec) + float(t.nanosec) * 1e-9


# -- checking the loopback restriction ----------------------------------------------------


def process_sockets(pid: int) -> list[tuple[str, str, int]]:
    """Every inet socket process ``pid`` holds: ``(protocol, local address, local port)``.

    Read from ``/proc/<pid>/fd`` and ``/proc/net/{udp,udp6,tcp,tcp6}`` (Linux); the protocol is
    ``udp``, ``udp6``, ``tcp`` or ``tcp6``; IPv6 addresses are given as the kernel's hex.

    Raises:
        KuriError: the process does not exist or its descriptors cannot be read.
    """
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError as exc:
        raise KuriError(f"/proc/{pid}/fd: cannot read the process's sockets ({exc})") from None
    inodes = set()
    for fd in fds:
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:  # closed meanwhile (the listing's own descriptor among them)
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        try:
            lines = Path(f"/proc/net/{proto}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) < 10 or cols[9] not in inodes:
                continue
            addr_hex, port_hex = cols[1].split(":")
            if proto.endswith("6"):
                addr = addr_hex
            else:
                addr = ".".join(str(b) for b in bytes.fromhex(addr_hex)[::-1])
            found.append((proto, addr, int(port_hex, 16)))
    return found
