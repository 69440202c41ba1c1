"""Play a bundle's signals on state changes: a small loop for the robot (or the simulator).

    python examples/08_deployment/01_state_loop.py BUNDLE [--backend mujoco] [--ros --dry-run]

Reads robot states ("idle", "searching", "has_item", "has_info") one per line from stdin — a
stand-in for whatever tells your robot what it is doing — and plays the matching signal:
``searching`` loops while the robot searches; the others play once, then ``idle`` loops.
Type a state and Enter to switch, Ctrl-D to quit.
"""

from __future__ import annotations

import argparse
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
    args = parser.parse_args()
    player = SignalPlayer(backend=args.backend)
    ros = None
    try:
        current = ""
        for line in ["idle", *sys.stdin]:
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
            player.play(visual, auditory, kinetic, loop=signal in LOOPING)
            current = signal
            print(f"playing {signal}", file=sys.stderr)
    except KeyboardInterrupt:
        pass
    finally:
        player.close()
        if ros is not None and ros.screen is not None:
            ros.screen.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
