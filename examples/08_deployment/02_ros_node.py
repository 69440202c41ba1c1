"""A ROS 1 node that plays the searching signal while the robot searches.

    rosrun <your_pkg> 02_ros_node.py _bundle:=/path/to/bundle.zip

Subscribes to ``/robot_state`` (std_msgs/String: idle, searching, has_item, has_info — rename
it to your robot's topic) and, on every change, plays that signal on the Kuri through
FollowJointTrajectory goals (head_controller, eyelids_controller) and the screen page. The
simulated player runs beside it as the clock (``--backend`` mujoco, headless). Needs rospy,
actionlib, control_msgs and trajectory_msgs (ROS 1) on the robot.
"""

from __future__ import annotations

import sys
from pathlib import Path


def main() -> int:
    try:
        import rospy  # type: ignore[import-not-found]
        from std_msgs.msg import String  # type: ignore[import-not-found]
    except ImportError:
        print("needs ROS 1: source /opt/ros/$ROS_DISTRO/setup.bash", file=sys.stderr)
        return 2
    from kuri_customizer.export.ros_output import ros_output_for_bundle
    from kuri_customizer.names import parse_signal
    from kuri_customizer.robot.player import SignalPlayer

    rospy.init_node("kuri_signals", disable_signals=True)
    bundle = Path(rospy.get_param("~bundle"))
    player = SignalPlayer(backend=rospy.get_param("~backend", "mujoco"))
    state = {"signal": "", "ros": None}

    def on_state(msg: String) -> None:
        signal = parse_signal(msg.data).value
        if signal == state["signal"]:
            return
        if state["ros"] is not None:
            player.remove_output(state["ros"])
            if state["ros"].screen is not None:
                state["ros"].screen.stop()
        ros, visual, auditory, kinetic = ros_output_for_bundle(
            bundle,
            signal,
            dry_run=False,
            host=rospy.get_param("~screen_host", "127.0.0.1"),
            port=int(rospy.get_param("~screen_port", 8090)),
        )
        player.add_output(ros)
        state.update(signal=signal, ros=ros)
        if visual or auditory or kinetic:
            player.play(visual, auditory, kinetic, loop=signal in ("idle", "searching"))

    rospy.Subscriber("/robot_state", String, on_state, queue_size=1)
    rospy.spin()
    player.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
