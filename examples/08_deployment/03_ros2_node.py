"""A ROS 2 node that plays a bundle's signals on the robot's state changes.

    python examples/08_deployment/03_ros2_node.py BUNDLE [--namespace kuri] [--duration 60]

Subscribes to ``robot_state`` (``std_msgs/String``: idle, searching, has_item, has_info —
rename it with ``--state-topic`` to your robot's own) and plays the matching signal through
:class:`kuri_customizer.export.ros2_output.Ros2Output`: the head and eyelid trajectories, the
chest-screen frames, the chest light and the stamped sound start. ``idle`` and ``searching``
loop, the others play once and then ``idle`` loops again. Starts with ``idle``. Try it against
the simulated Kuri::

    kuri-customizer robot serve --ros2 &
    python examples/08_deployment/03_ros2_node.py alice-bundle

and publish a state from any ROS 2 process on the same domain (where the ROS 2 command-line
tools are installed: ``ros2 topic pub --once /robot_state std_msgs/String "{data: searching}"``;
the tests publish it with rclpy).

Loopback-only middleware (the shipped Fast DDS profile) unless ``--ros2-network environment``.
"""

from __future__ import annotations

import argparse
import signal as signals
import sys
import threading
from pathlib import Path
from typing import Any

from kuri_customizer.errors import KuriError
from kuri_customizer.export.bundle import load_bundle_signal
from kuri_customizer.export.ros2_output import Ros2Node, Ros2Output
from kuri_customizer.names import parse_signal
from kuri_customizer.robot.player import SignalPlayer

LOOPING = {"idle", "searching"}


class SignalNode:
    """Plays the signal of each state it is told, once its robot's subscribers have matched."""

    def __init__(self, bundle: Path, output: Ros2Output, player: SignalPlayer) -> None:
        self.bundle = bundle
        self.output = output
        self.player = player
        self.current = ""
        self._lock = threading.Lock()

    def on_state(self, text: str) -> None:
        try:
            signal = parse_signal(text.strip()).value
        except KuriError as exc:
            print(exc, file=sys.stderr)
            return
        with self._lock:
            if signal == self.current and signal in LOOPING and self.player.is_playing:
                return
            visual, auditory, kinetic = load_bundle_signal(self.bundle, signal)
            if not (visual or auditory or kinetic):
                print(f"{signal}: nothing chosen for this signal", file=sys.stderr)
                return
            self.output.set_signal(visual=visual, auditory=auditory, kinetic=kinetic)
            self.output.wait_for_subscribers(10.0)
            self.player.play(visual, auditory, kinetic, loop=signal in LOOPING)
            self.current = signal
        print(f"playing {signal}", file=sys.stderr, flush=True)

    def back_to_idle(self) -> None:
        """After a signal that plays once, loop idle again."""
        if self.current not in LOOPING and not self.player.is_playing:
            self.on_state("idle")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bundle", type=Path)
    parser.add_argument("--namespace", default="")
    parser.add_argument("--state-topic", default="robot_state")
    parser.add_argument("--backend", default="mujoco")
    parser.add_argument("--ros2-network", default="loopback", choices=("loopback", "environment"))
    parser.add_argument("--duration", type=float, default=None, help="Stop after S seconds.")
    args = parser.parse_args()
    try:
        output = Ros2Output(namespace=args.namespace, network=args.ros2_network)
        listener = Ros2Node(
            "kuri_signals", namespace=args.namespace, network=args.ros2_network, spin=True
        )
    except KuriError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from std_msgs.msg import String

    player = SignalPlayer(backend=args.backend, outputs=[output])
    node = SignalNode(args.bundle, output, player)
    done = threading.Event()
    signals.signal(signals.SIGTERM, lambda *_: done.set())

    def on_msg(msg: Any) -> None:
        try:
            node.on_state(msg.data)
        except KuriError as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)

    listener.node.create_subscription(String, args.state_topic, on_msg, listener.qos())
    try:
        node.on_state("idle")
        print(f"listening on {listener.resolve(args.state_topic)}", file=sys.stderr, flush=True)
        deadline = None if args.duration is None else args.duration
        waited = 0.0
        while not done.wait(0.2):
            waited += 0.2
            node.back_to_idle()
            if deadline is not None and waited >= deadline:
                break
    except KeyboardInterrupt:
        pass
    except KuriError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        player.close()
        listener.close()
        output.linger(0.3)
        output.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
