"""Drive a real Kuri (ROS 1) from the signal player: FollowJointTrajectory goals.

    goals = build_goals(kinetic)              # pure: two goals, head and eyelids
    out = RosOutput(dry_run=True)             # prints the goals as JSON instead of sending
    out.set_signal(kinetic=kinetic, visual=visual)
    player.add_output(out)

The head goes to ``head_controller/follow_joint_trajectory`` (head_1_joint, head_2_joint) and
the eyelids to ``eyelids_controller/follow_joint_trajectory`` (eyelids_joint). Each trajectory
keeps the movement's own timing: point i is due ``lead_in_s + (t_i - t_0)`` after the goal
starts (the lead-in lets the controller reach the first pose from wherever the head is).
Velocities are central differences clipped to Kuri's limits; positions are clipped to the
working ranges. The real Kuri has no screen: the animation is served as a full-screen page
(:class:`kuri_customizer.export.screen.ScreenServer`) and, optionally, approximated on the chest
light by the mean colour of each frame.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.export.bundle import bundle_gif, load_bundle_signal
from kuri_customizer.export.media import gif_bytes
from kuri_customizer.export.screen import ScreenServer
from kuri_customizer.library.records import (
    JOINT_MAX,
    JOINT_MIN,
    JOINT_NAMES,
    JOINT_VELOCITY_LIMIT,
    AuditoryData,
    KineticData,
    VisualData,
)

HEAD_ACTION = "head_controller/follow_joint_trajectory"
EYELIDS_ACTION = "eyelids_controller/follow_joint_trajectory"
ROS_INSTALL_HINT = (
    "the ros output needs ROS 1 (rospy, actionlib, control_msgs, trajectory_msgs): on the robot "
    "run `sudo apt install ros-$ROS_DISTRO-rospy ros-$ROS_DISTRO-actionlib "
    "ros-$ROS_DISTRO-control-msgs ros-$ROS_DISTRO-trajectory-msgs` and `source "
    "/opt/ros/$ROS_DISTRO/setup.bash`, or use --dry-run"
)


def joint_velocities(trajectory: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Per-sample joint velocities, shape (T, 3), rad/s, clipped to Kuri's limits.

    Central differences inside, one-sided at the ends; zero at both ends so the head comes to
    rest.
    """
    traj = np.asarray(trajectory, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    vel = np.zeros_like(traj)
    if len(traj) >= 3:
        vel[1:-1] = (traj[2:] - traj[:-2]) / (t[2:] - t[:-2])[:, None]
    return np.clip(vel, -JOINT_VELOCITY_LIMIT, JOINT_VELOCITY_LIMIT)


def build_goals(kinetic: KineticData, *, lead_in_s: float = 0.25) -> list[dict[str, Any]]:
    """The FollowJointTrajectory goals for one movement, as plain dicts.

    Args:
        kinetic: the movement, trajectory shape (T, 3) radians [pan, tilt, eyelids].
        lead_in_s: seconds before the first sample is due (≥ 0).

    Returns:
        ``[head_goal, eyelids_goal]``; each ``{"action", "trajectory": {"joint_names",
        "points": [{"positions", "velocities", "time_from_start"}]}}`` with
        ``time_from_start`` in seconds, strictly increasing.

    Raises:
        ValidationError: for an empty trajectory, wrong shape, non-finite values or times that
            do not strictly increase.
    """
    traj = np.asarray(kinetic.trajectory, dtype=np.float64)
    if traj.ndim != 2 or traj.shape[1] != 3 or len(traj) < 1:
        raise ValidationError(f"kinetic: trajectory of shape {traj.shape}; expected (T, 3), T ≥ 1")
    t = np.asarray(kinetic.t, dtype=np.float64)
    if not (np.all(np.isfinite(traj)) and np.all(np.isfinite(t))):
        raise ValidationError("kinetic: trajectory and times must be finite")
    if len(t) != len(traj) or np.any(np.diff(t) <= 0):
        raise ValidationError("kinetic: sample times must strictly increase, one per sample")
    if lead_in_s < 0:
        raise ValidationError(f"lead_in_s: {lead_in_s} must be >= 0")
    pos = np.clip(traj, JOINT_MIN, JOINT_MAX)
    vel = joint_velocities(pos, t)
    tfs = float(lead_in_s) + (t - t[0])
    # A point due "now" makes the controller jump: the first one is due at least 1 ms in.
    tfs = tfs + max(0.0, 1e-3 - float(tfs[0]))
    goals = []
    for action, cols in ((HEAD_ACTION, (0, 1)), (EYELIDS_ACTION, (2,))):
        points = [
            {
                "positions": [round(float(pos[i, c]), 6) for c in cols],
                "velocities": [round(float(vel[i, c]), 6) for c in cols],
                "time_from_start": float(tfs[i]),
            }
            for i in range(len(pos))
        ]
        goals.append(
            {
                "action": action,
                "trajectory": {"joint_names": [JOINT_NAMES[c] for c in cols], "points": points},
            }
        )
    return goals


def chest_light_colors(frames: np.ndarray) -> np.ndarray:
    """The mean colour of every frame, shape (T, 3) uint8 — a chest-light approximation."""
    arr = np.asarray(frames)
    if arr.ndim != 4 or arr.shape[-1] != 3:
        raise ValidationError(f"visual: frames of shape {arr.shape}; expected (T, H, W, 3)")
    return np.round(arr.reshape(len(arr), -1, 3).mean(axis=1)).astype(np.uint8)


class RosOutput:
    """A :class:`~kuri_customizer.robot.outputs.PlayerOutput` that sends the movement to a real
    Kuri as FollowJointTrajectory goals when a playback starts (or prints them in dry-run)."""

    def __init__(
        self,
        dry_run: bool,
        *,
        lead_in_s: float = 0.25,
        chest_light: bool = False,
        screen: ScreenServer | None = None,
        stream: TextIO | None = None,
    ) -> None:
        """Create the output.

        Args:
            dry_run: print the goals (JSON, one object per line) instead of sending them.
            lead_in_s: see :func:`build_goals`.
            chest_light: also compute the mean colour of each screen frame for the chest light
                (recorded in ``chest``; printed in dry-run).
            screen: a started :class:`ScreenServer` that shows the animation while it plays.
            stream: where dry-run output goes (default stdout).

        Raises:
            KuriError: not dry-run and rospy / actionlib / control_msgs are missing (the message
                says what to install).
        """
        self.dry_run = dry_run
        self.lead_in_s = lead_in_s
        self.chest_light = chest_light
        self.stream = stream or sys.stdout
        self.screen = screen
        self._gif: bytes | None = None
        self.sent: list[dict[str, Any]] = []
        self.chest: list[tuple[float, list[int]]] = []
        self._kinetic: KineticData | None = None
        self._streaming = False
        self._tick_s = 1.0 / 30
        self._colors: np.ndarray | None = None
        self._clients: dict[str, Any] = {}
        self._ros: dict[str, Any] = {}
        if not dry_run:
            self._connect()

    def _connect(self) -> None:
        try:
            import actionlib  # type: ignore[import-not-found]
            import rospy  # type: ignore[import-not-found]
            from control_msgs.msg import (  # type: ignore[import-not-found]
                FollowJointTrajectoryAction,
                FollowJointTrajectoryGoal,
            )
            from trajectory_msgs.msg import (  # type: ignore[import-not-found]
                JointTrajectory,
                JointTrajectoryPoint,
            )
        except ImportError as exc:
            raise KuriError(f"{ROS_INSTALL_HINT} (missing: {exc.name})") from None
        if not rospy.core.is_initialized():
            rospy.init_node("kuri_customizer_player", anonymous=True, disable_signals=True)
        self._ros = {
            "rospy": rospy,
            "Goal": FollowJointTrajectoryGoal,
            "JointTrajectory": JointTrajectory,
            "Point": JointTrajectoryPoint,
        }
        for action in (HEAD_ACTION, EYELIDS_ACTION):
            client = actionlib.SimpleActionClient(action, FollowJointTrajectoryAction)
            if not client.wait_for_server(rospy.Duration(5.0)):
                raise KuriError(f"ros: no action server at {action} (is the Kuri driver running?)")
            self._clients[action] = client

    def set_signal(
        self,
        *,
        visual: VisualData | None = None,
        auditory: AuditoryData | None = None,
        kinetic: KineticData | None = None,
        gif: bytes | None = None,
    ) -> None:
        """Tell the output what the next playback plays (the player hands outputs only ticks).

        ``gif`` is what the screen page shows (the bundle's GIF); made from ``visual`` when
        omitted and a screen is attached.
        """
        self._kinetic = kinetic
        if gif is None and visual is not None and self.screen is not None:
            gif = gif_bytes(visual)
        self._gif = gif
        self._colors = chest_light_colors(visual.frames) if visual is not None else None

    # -- PlayerOutput ----------------------------------------------------------------------

    def on_start(self, info: dict) -> None:
        """Send (or print) the goals of the movement set by :meth:`set_signal` or
        ``info["kinetic_data"]``; without either, stream each control tick as a one-point goal
        (the study's way: every sample a short command)."""
        if self.screen is not None:
            self.screen.show(self._gif)
        kinetic = info.get("kinetic_data") if isinstance(info, dict) else None
        kinetic = kinetic if isinstance(kinetic, KineticData) else self._kinetic
        hz = info.get("control_hz") if isinstance(info, dict) else None
        self._tick_s = 1.0 / float(hz) if isinstance(hz, (int, float)) and hz > 0 else 1.0 / 30
        self._streaming = kinetic is None and bool(
            info.get("has_kinetic", True) if isinstance(info, dict) else True
        )
        if kinetic is None:
            return
        for goal in build_goals(kinetic, lead_in_s=self.lead_in_s):
            self._emit(goal)

    def _emit(self, goal: dict[str, Any]) -> None:
        self.sent.append(goal)
        if self.dry_run:
            self.stream.write(json.dumps(goal) + "\n")
            self.stream.flush()
        else:
            self._send(goal)

    def _send(self, goal: dict[str, Any]) -> None:
        ros = self._ros
        msg = ros["Goal"]()
        traj = ros["JointTrajectory"]()
        traj.joint_names = goal["trajectory"]["joint_names"]
        for p in goal["trajectory"]["points"]:
            point = ros["Point"]()
            point.positions = p["positions"]
            point.velocities = p["velocities"]
            point.time_from_start = ros["rospy"].Duration.from_sec(p["time_from_start"])
            traj.points.append(point)
        traj.header.stamp = ros["rospy"].Time.now()
        msg.trajectory = traj
        self._clients[goal["action"]].send_goal(msg)

    def on_joints(self, t: float, commanded: np.ndarray, executed: np.ndarray) -> None:
        """Streaming mode only: send this tick's target, due one tick from now."""
        if not self._streaming:
            return
        q = np.asarray(commanded, dtype=np.float64).reshape(1, 3)
        tick = KineticData(trajectory=q, rate=1.0 / self._tick_s)
        for goal in build_goals(tick, lead_in_s=self._tick_s):
            self._emit(goal)

    def on_frame(self, t: float, index: int, frame: np.ndarray) -> None:
        """Approximate the frame on the chest light (mean colour), when asked."""
        if not self.chest_light:
            return
        if self._colors is not None and 0 <= index < len(self._colors):
            color = [int(c) for c in self._colors[index]]
        else:
            color = [int(c) for c in chest_light_colors(frame[None])[0]]
        self.chest.append((float(t), color))

    def on_sound(self, t: float, sound: AuditoryData) -> float | None:
        """The robot-side player's own audio output plays the sound."""
        return None

    def on_stop(self, t: float, reason: str) -> None:
        """Cancel the goals when stopped early; in dry-run print a summary line."""
        self._streaming = False
        if self.screen is not None:
            self.screen.show(None)
        if self.dry_run:
            summary = {"stopped": reason, "t": round(float(t), 3), "goals": len(self.sent)}
            if self.chest_light:
                summary["chest_light_frames"] = len(self.chest)
            self.stream.write(json.dumps(summary) + "\n")
            self.stream.flush()
            return
        if reason != "finished":
            for client in self._clients.values():
                client.cancel_all_goals()


def ros_output_for_bundle(
    path: Any,
    signal: str,
    *,
    dry_run: bool,
    serve_screen: bool = True,
    host: str = "127.0.0.1",
    port: int = 0,
    chest_light: bool = False,
    stream: TextIO | None = None,
) -> tuple[RosOutput, VisualData | None, AuditoryData | None, KineticData | None]:
    """A :class:`RosOutput` prepared for one signal of a bundle, and the signal's data.

    With ``serve_screen`` a :class:`ScreenServer` serving the bundle's GIF is started (its URL
    is ``output.screen.url``); stop it with ``output.screen.stop()``.
    """

    visual, auditory, kinetic = load_bundle_signal(Path(path), signal)
    screen = ScreenServer(host=host, port=port).start() if serve_screen else None
    out = RosOutput(dry_run, chest_light=chest_light, screen=screen, stream=stream)
    out.set_signal(visual=visual, kinetic=kinetic, gif=bundle_gif(Path(path), signal))
    return out, visual, auditory, kinetic
