"""Play a bundle's signals on state changes: a small loop for the robot (or the simulator).

    python examples/08_deployment/01_state_loop.py BUNDLE [--backend mujoco] [--ros --dry-run]
    python examples/08_deployment/01_state_loop.py BUNDLE --ros2 [--namespace kuri]

Reads robot states ("idle", "searching", "has_item", "has_info") one per line from stdin — a
stand-in for whatever tells your robot what it is doing — and plays the matching signal:
``searching`` loops while the robot searches; the others play once, then ``idle`` loops.
Type a state and Enter to switch, Ctrl-D to quit (after a signal that plays once has ended).

``--ros`` sends the movement to a real Kuri as ROS 1 goals (``--dry-run`` prints them);
``--ros2`` publishes every signal on ROS 2 (trajectories, screen frames, chest light, sound
start) for a robot or for ``kuri-customizer robot serve --ros2``, loopback-only unless
``--ros2-network environment``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

from kuri_customizer.errors import KuriError
from kuri_customizer.export.bundle import load_bundle_signal
from kuri_customizer.export.ros_output import ros_output_for_bundle
from kuri_customizer.names import parse_signal
from kuri_customizer.robot.player import SignalPlayer

LOOPING = {"idle", "searching"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bundle", type=Path)
    parser.add_argument("--backend", default="mujoco")
    parser.add_argument("--ros", action="store_true", help="Also drive a real Kuri (ROS 1).")
    parser.add_argument("--dry-run", action="store_true", help="With --ros: print the goals.")
    parser.add_argument("--ros2", action="store_true", help="Also publish on ROS 2.")
    parser.add_argument("--namespace", default="", help="With --ros2: the node's namespace.")
    parser.add_argument("--ros2-network", default="loopback", choices=("loopback", "environment"))
    args = parser.parse_args()
    ros2 = None
    if args.ros2:
        from kuri_customizer.export.ros2_output import Ros2Output

        try:
            ros2 = Ros2Output(namespace=args.namespace, network=args.ros2_network)
        except KuriError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    player = SignalPlayer(backend=args.backend, outputs=[ros2] if ros2 else [])
    ros = None
    try:
        current = ""
        for line in itertools.chain(["idle"], sys.stdin):  # line by line, as typed
            try:
                signal = parse_signal(line.strip()).value
            except KuriError as exc:
                print(exc, file=sys.stderr)
                continue
            if signal == current and signal in LOOPING:
                continue
            visual, auditory, kinetic = load_bundle_signal(args.bundle, signal)
            if not (visual or auditory or kinetic):
                print(f"{signal}: nothing chosen for this signal", file=sys.stderr)
                continue
            if ros is not None:
                player.remove_output(ros)
                if ros.screen is not None:
                    ros.screen.stop()
            if args.ros:
                ros, *_ = ros_output_for_bundle(args.bundle, signal, dry_run=args.dry_run)
                player.add_output(ros)
                if ros.screen is not None:
                    print(f"screen page: {ros.screen.url}", file=sys.stderr)
            if ros2 is not None:
                ros2.set_signal(visual=visual, auditory=auditory, kinetic=kinetic)
                try:  # the robot hears the first trajectory: its subscribers have matched
                    ros2.wait_for_subscribers(10.0)
                except KuriError as exc:
                    print(f"error: {exc}", file=sys.stderr)
                    return 2
            player.play(visual, auditory, kinetic, loop=signal in LOOPING)
            current = signal
            print(f"playing {signal}", file=sys.stderr)
        if current not in LOOPING:
            player.wait(60.0)  # let a signal that plays once finish before quitting
    except KeyboardInterrupt:
        pass
    finally:
        player.close()
        if ros2 is not None:
            ros2.linger(0.3)
            ros2.close()
        if ros is not None and ros.screen is not None:
            ros.screen.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
