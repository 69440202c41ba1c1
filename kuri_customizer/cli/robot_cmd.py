"""Commands of the simulated Kuri: check the head controller, play signals, render images.

kuri-customizer robot check --backend pybullet --limit 100
kuri-customizer robot check --collection mine --json
kuri-customizer play kinetic:83 visual:12 auditory:5 --record run.npz
kuri-customizer play kinetic:83 --fast --record run.npz
kuri-customizer play --config bundle.zip --signal idle --output ros --dry-run
kuri-customizer play --config bundle.zip --signal idle --output ros2 --namespace kuri
kuri-customizer robot serve --ros2 --namespace kuri
kuri-customizer render kinetic:83 --time 2.5 -o mid.png
"""

from __future__ import annotations

import itertools
import math
import signal as signals
import sys
import threading
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from kuri_customizer.cli.common import DataDirOpt, JsonOpt, print_json, resolve_data_dir
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.names import Modality

if TYPE_CHECKING:
    from kuri_customizer.robot.player import SignalPlayer

robot_app = typer.Typer(
    help="The simulated Kuri: tracking checks of the head controller, a ROS 2 robot node.",
    no_args_is_help=True,
)

BackendOpt = Annotated[
    str, typer.Option("--backend", "-b", help="Simulation backend: mujoco or pybullet.")
]
NamespaceOpt = Annotated[
    str, typer.Option("--namespace", help="ROS 2: the node's namespace (topics resolve under it).")
]
TopicOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--topic",
        help="ROS 2: rename a topic, KEY=NAME (head, eyelids, image, chest_light, sound_start, "
        "joint_states); repeatable.",
    ),
]
NetworkOpt = Annotated[
    str,
    typer.Option(
        "--ros2-network",
        help="ROS 2: loopback (the shipped 127.0.0.1-only Fast DDS profile) or environment "
        "(the ROS environment variables as set, for a robot on a real network).",
    ),
]


def register(app: typer.Typer) -> None:
    """Add ``robot check``, ``robot serve``, ``play`` and ``render`` to the CLI."""
    robot_app.command("check")(check)
    robot_app.command("serve")(serve)
    app.add_typer(robot_app, name="robot")
    app.command("play")(play)
    app.command("render")(render)


def check(
    backend: BackendOpt = "mujoco",
    collection: Annotated[
        str | None,
        typer.Option("--collection", "-c", help="Imported collection to check (default: builtin)."),
    ] = None,
    files: Annotated[
        list[Path] | None,
        typer.Option("--file", "-f", help="Also check a CSV/NPY trajectory file (repeatable)."),
    ] = None,
    limit: Annotated[
        int | None,
        typer.Option("--limit", "-n", help="Check only the first N behaviors.", min=1),
    ] = None,
    summary_only: Annotated[
        bool, typer.Option("--summary-only", help="Print only the summary table.")
    ] = False,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Run every kinetic behavior faster than real time and report its tracking.

    Per behavior: feasible (within Kuri's ranges and speed limits) or the violations, and the
    RMS deviation of the executed trajectory from the velocity-limited reference and from the
    commanded one. Exit status 1 when a behavior is outside the bounds.
    """
    from tqdm import tqdm

    from kuri_customizer.robot.backends import make_backend
    from kuri_customizer.robot.behaviors import (
        kinetic_count,
        kinetic_items,
        load_trajectory_file,
    )
    from kuri_customizer.robot.check import check_behavior, summarize

    items: list[tuple[str, Any]] = [(str(f), load_trajectory_file(f)) for f in files or []]
    only_files = bool(files) and collection is None
    total = len(items)
    if not only_files:
        if data_dir is not None:
            data_dir = resolve_data_dir(data_dir)  # a bad --data-dir fails here, in one line
        n = kinetic_count(collection=collection, data_dir=data_dir)
        total += min(n, limit) if limit else n
    sim = make_backend(backend)
    checks = []
    try:
        stream = iter(items)
        if not only_files:
            stream = itertools.chain(
                stream, kinetic_items(collection=collection, data_dir=data_dir, limit=limit)
            )
        with tqdm(
            total=total,
            desc=f"robot check ({backend})",
            unit="behavior",
            file=sys.stderr,
            disable=None,
        ) as bar:
            for ref, data in stream:
                checks.append(check_behavior(sim, data, ref=ref))
                bar.update(1)
    finally:
        sim.close()
    if not checks:
        raise ValidationError("robot check: nothing to check")
    summary = summarize(checks)
    if json_out:
        print_json(
            {
                "backend": backend,
                "summary": summary.as_dict(),
                "behaviors": [c.as_dict() for c in checks],
            }
        )
    else:
        if not summary_only:
            typer.echo(
                f"{'behavior':<22} {'feasible':<8} {'rms ref (pan tilt lids)':<26} "
                f"{'rms cmd (pan tilt lids)':<26} violations"
            )
            for c in checks:
                typer.echo(
                    f"{c.ref:<22} {'yes' if c.feasible else 'no':<8} {_triple(c.rms_reference):<26} "
                    f"{_triple(c.rms_commanded):<26} {', '.join(c.feasibility.violations()) or '-'}"
                )
            typer.echo("")
        s = summary
        typer.echo(
            f"backend {backend}: {s.count} behaviors, {s.feasible} feasible, "
            f"{s.count - s.feasible} over the limits, {s.within_bounds} within bounds"
        )
        typer.echo(f"{'rad RMS vs reference':<28} {'pan':>8} {'tilt':>8} {'eyelids':>8}")
        for label, row in (
            ("median", s.median_rms_reference),
            ("p95", s.p95_rms_reference),
            ("max", s.max_rms_reference),
            ("max vs commanded (feasible)", s.max_rms_commanded_feasible),
        ):
            typer.echo(f"{label:<28} " + " ".join(f"{x:8.4f}" for x in row))
        typer.echo(
            f"{'max executed speed (rad/s)':<28} "
            + " ".join(f"{x:8.3f}" for x in s.max_speed_executed)
            + "   (limits 2, 2, 10)"
        )
    if summary.within_bounds < summary.count:
        raise typer.Exit(1)


def _triple(x: Any) -> str:
    return " ".join(f"{float(v):.4f}" for v in x)


def play(
    ids: Annotated[
        list[str] | None,
        typer.Argument(help="Behavior refs (at most one per modality) or a CSV/NPY trajectory."),
    ] = None,
    backend: BackendOpt = "mujoco",
    loop: Annotated[
        bool, typer.Option("--loop", help="Repeat until interrupted (or --cycles).")
    ] = False,
    cycles: Annotated[
        int | None, typer.Option("--cycles", help="With --loop: stop after N cycles.", min=1)
    ] = None,
    speaker: Annotated[
        bool, typer.Option("--speaker", help="Play the sound on this computer.")
    ] = False,
    record: Annotated[
        Path | None, typer.Option("--record", help="Save the playback's timing to FILE.npz.")
    ] = None,
    realtime: Annotated[
        bool,
        typer.Option("--realtime/--fast", help="Follow the clock, or run as fast as possible."),
    ] = True,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="A deployment bundle (folder, .zip, signals.json)."),
    ] = None,
    signal: Annotated[
        str | None, typer.Option("--signal", help="With --config: the signal to play.")
    ] = None,
    output: Annotated[
        str | None,
        typer.Option(
            "--output", help="Also send the playback to: ros (ROS 1 goals) or ros2 (topics)."
        ),
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="With --output ros: print the goals, send nothing.")
    ] = False,
    namespace: NamespaceOpt = "",
    topic: TopicOpt = None,
    ros2_network: NetworkOpt = "loopback",
    wait_s: Annotated[
        float,
        typer.Option(
            "--wait", help="With --output ros2: seconds to wait for the robot's subscribers."
        ),
    ] = 10.0,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Play behaviors (or a bundle's signal) on the simulated Kuri, headless."""
    from kuri_customizer.robot.player import SignalPlayer
    from kuri_customizer.robot.recorder import RecorderOutput

    if record is not None and record.suffix.lower() != ".npz":
        raise ValidationError(f"--record {record}: expected a file name ending in .npz")
    if output not in (None, "ros", "ros2"):
        raise ValidationError(f"--output {output!r}: expected ros or ros2")
    if dry_run and output != "ros":
        raise ValidationError("--dry-run: only meaningful with --output ros")
    if output != "ros2" and (namespace or topic or ros2_network != "loopback"):
        raise ValidationError("--namespace / --topic / --ros2-network: only with --output ros2")
    if output == "ros2" and not realtime:
        raise ValidationError("--output ros2 --fast: a robot plays in real time; drop --fast")
    if not (math.isfinite(wait_s) and wait_s >= 0):
        raise ValidationError(f"--wait {wait_s}: expected seconds >= 0")
    if cycles is not None and not loop:
        raise ValidationError("--cycles: only meaningful with --loop")
    if loop and not realtime and cycles is None:
        raise ValidationError("--loop --fast: give --cycles N (a fast endless loop never ends)")
    visual, auditory, kinetic, labels = _resolve_play(ids or [], config, signal, data_dir)
    outputs: list[Any] = []
    recorder = RecorderOutput(record)
    outputs.append(recorder)
    if speaker:
        from kuri_customizer.robot.speaker import SpeakerOutput

        outputs.append(SpeakerOutput())
    if output == "ros":
        from kuri_customizer.export.ros_output import RosOutput

        ros = RosOutput(dry_run=dry_run)
        # The player hands outputs only ticks; give the ROS output the whole movement so it
        # sends one timed FollowJointTrajectory goal per controller instead of a goal per tick.
        ros.set_signal(visual=visual, auditory=auditory, kinetic=kinetic)
        outputs.append(ros)
    ros2 = None
    if output == "ros2":
        ros2 = _ros2_output(visual, auditory, kinetic, namespace, topic, ros2_network, wait_s)
        outputs.append(ros2)
    try:
        player = SignalPlayer(backend, outputs, realtime=realtime)
    except BaseException:
        if ros2 is not None:
            ros2.close()
        raise
    with warnings.catch_warnings():
        # A missing sound device and the like: one plain line, not a Python warning dump.
        warnings.showwarning = _one_line_warning
        try:
            interrupted = _run_player(player, visual, auditory, kinetic, loop, cycles, labels)
        finally:
            if ros2 is not None:
                ros2.linger(0.3)  # reliable messages still in flight reach the robot
                ros2.close()
    timing = recorder.timing()
    timing_out = {k: (None if math.isnan(v) else round(v, 6)) for k, v in timing.items()}
    result: dict[str, Any] = {
        "behaviors": labels,
        "backend": backend,
        "realtime": realtime,
        "reason": player.last_reason,
        "joint_ticks": len(recorder.joint_t),
        "frames": len(recorder.frame_t),
        "sounds": len(recorder.sound_request_t),
        "timing": timing_out,
        "record": str(record) if record else None,
    }
    if ros2 is not None:
        result["ros2"] = {"topics": ros2.resolved_topics(), "published": dict(ros2.counts)}
    if json_out:
        print_json(result)
    else:
        typer.echo(
            f"played {' + '.join(labels)} on {backend} ({player.last_reason}): "
            f"{result['joint_ticks']} joint ticks, {result['frames']} frames, {result['sounds']} sound starts"
        )
        t = timing_out
        typer.echo(
            f"joint rate {t['joint_rate_hz']} Hz, frame rate {t['frame_rate_hz']} Hz, "
            f"start skew {t['start_skew_s']} s"
        )
        if ros2 is not None:
            c = ros2.counts
            typer.echo(
                f"ros2: {c['trajectories']} trajectories on {ros2.resolved_topics()['head']} and "
                f"{ros2.resolved_topics()['eyelids']}, {c['images']} images, "
                f"{c['chest_light']} chest-light colours, {c['sound_starts']} sound starts"
            )
        if record:
            typer.echo(f"recorded {record}")
    if player.last_reason.startswith("error"):
        raise KuriError(f"playback failed: {player.last_reason[len('error: ') :]}")
    if interrupted:
        raise typer.Exit(130)


def _ros2_output(
    visual: Any,
    auditory: Any,
    kinetic: Any,
    namespace: str,
    topic: list[str] | None,
    network: str,
    wait_s: float,
) -> Any:
    """The ROS 2 output of ``play``, connected: it returns once the robot's subscribers matched."""
    from kuri_customizer.export.ros2_output import Ros2Output, Ros2Topics

    topics = Ros2Topics.with_overrides(topic)
    out = Ros2Output(namespace=namespace, topics=topics, network=network)
    try:
        out.set_signal(visual=visual, auditory=auditory, kinetic=kinetic)
        keys = ("head", "eyelids") if kinetic is not None else ("image",) if visual else ()
        if keys:
            out.wait_for_subscribers(wait_s, keys=keys)
    except BaseException:
        out.close()
        raise
    return out


def serve(
    ros2: Annotated[
        bool, typer.Option("--ros2", help="Serve the simulated Kuri as a ROS 2 node.")
    ] = False,
    backend: BackendOpt = "mujoco",
    namespace: NamespaceOpt = "",
    topic: TopicOpt = None,
    ros2_network: NetworkOpt = "loopback",
    duration: Annotated[
        float | None,
        typer.Option("--duration", help="Stop after this many seconds (default: until Ctrl-C)."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Run the simulated Kuri as a robot: it executes the JointTrajectory topics in the
    simulator (as the app) and publishes sensor_msgs/JointState at 30 Hz."""

    if not ros2:
        raise ValidationError("robot serve: give --ros2 (the robot's only transport for now)")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ValidationError(f"--duration {duration}: expected seconds > 0")
    from kuri_customizer.export.ros2_output import Ros2Topics
    from kuri_customizer.robot.ros2_serve import SimulatedKuri

    topics = Ros2Topics.with_overrides(topic)
    sim = SimulatedKuri(backend=backend, namespace=namespace, topics=topics, network=ros2_network)
    done = threading.Event()
    previous = signals.signal(signals.SIGTERM, lambda *_: done.set())
    interrupted = False
    try:
        sim.start()
        names = sim.resolved_topics()
        typer.echo(
            f"serving the simulated Kuri ({backend}) on ROS 2: trajectories from {names['head']} "
            f"and {names['eyelids']}, joint states on {names['joint_states']} at "
            f"{sim.rate_hz:g} Hz (Ctrl-C to stop)",
            err=True,
        )
        try:
            done.wait(duration)
        except KeyboardInterrupt:
            interrupted = True
    finally:
        signals.signal(signals.SIGTERM, previous)
        stats = sim.stats()
        sim.stop()
    summary = {
        "backend": backend,
        "topics": names,
        "trajectories": stats["trajectories"],
        "joint_states": stats["joint_states"],
        "joint_state_rate_hz": stats["joint_state_rate_hz"],
        "images": stats["images"],
        "image_rate_hz": stats["image_rate_hz"],
        "image_size": stats["image_size"],
        "chest_light": stats["chest_light"],
        "sound_starts": len(stats["sound_starts"]),
        "sound_to_first_tick_s": stats["sound_to_first_tick_s"],
    }
    if json_out:
        print_json(summary)
    else:
        typer.echo(
            f"served: {summary['trajectories']} trajectories, {summary['joint_states']} joint "
            f"states, {summary['images']} images, {summary['chest_light']} chest-light colours, "
            f"{summary['sound_starts']} sound starts"
        )
    if interrupted:
        raise typer.Exit(130)


def _one_line_warning(message: Any, category: Any, *args: Any, **kwargs: Any) -> None:
    typer.echo(f"warning: {message}", err=True)


def _run_player(
    player: SignalPlayer,
    visual: Any,
    auditory: Any,
    kinetic: Any,
    loop: bool,
    cycles: int | None,
    labels: list[str],
) -> bool:
    """Play and wait; True when interrupted (Ctrl-C stops the playback cleanly)."""
    interrupted = False
    try:
        player.play(
            visual,
            auditory,
            kinetic,
            loop=loop,
            cycles=cycles,
            info={"behaviors": labels, "cycles": cycles if loop else 1},
        )
        try:
            while not player.wait(0.2):
                pass
        except KeyboardInterrupt:
            interrupted = True
            player.stop()
    finally:
        player.close()
    return interrupted


def _resolve_play(
    ids: list[str], config: Path | None, signal: str | None, data_dir: Path | None
) -> tuple[Any, Any, Any, list[str]]:
    if data_dir is not None:
        data_dir = resolve_data_dir(data_dir)  # a bad --data-dir fails here, in one line
    if config is not None:
        if ids:
            raise ValidationError("play: give behavior IDs or --config, not both")
        if signal is None:
            raise ValidationError(
                "--config: also give --signal (idle, searching, has_item, has_info)"
            )
        from kuri_customizer.export.bundle import load_bundle_signal

        visual, auditory, kinetic = load_bundle_signal(config, signal)
        if visual is None and auditory is None and kinetic is None:
            raise ValidationError(f"{config}: signal {signal!r} has no behavior in any modality")
        return visual, auditory, kinetic, [f"{config}#{signal}"]
    if signal is not None:
        raise ValidationError("--signal: only meaningful with --config")
    if not ids:
        raise ValidationError("play: give at least one behavior ID (e.g. kinetic:83) or --config")
    from kuri_customizer.robot.behaviors import load_item

    found: dict[Modality, Any] = {}
    labels = []
    for text in ids:
        modality, data = load_item(text, data_dir=data_dir)
        if modality in found:
            raise ValidationError(
                f"play: {text!r} is a second {modality.value} behavior; give at most one per modality"
            )
        found[modality] = data
        labels.append(text)
    return (
        found.get(Modality.VISUAL),
        found.get(Modality.AUDITORY),
        found.get(Modality.KINETIC),
        labels,
    )


def render(
    ids: Annotated[
        list[str] | None,
        typer.Argument(help="Behaviors to show (kinetic pose, visual frame), one per modality."),
    ] = None,
    out: Annotated[Path, typer.Option("--output", "-o", help="PNG file to write.")] = Path(
        "kuri.png"
    ),
    time_s: Annotated[
        float | None,
        typer.Option("--time", "-t", help="Seconds into the behavior (default: middle)."),
    ] = None,
    pose: Annotated[
        str | None,
        typer.Option("--pose", help="Joint angles PAN,TILT,EYELIDS (radians) instead."),
    ] = None,
    width: Annotated[int, typer.Option("--width", min=16, max=1280)] = 800,
    height: Annotated[int, typer.Option("--height", min=16, max=1280)] = 800,
    data_dir: DataDirOpt = None,
) -> None:
    """Render the Kuri offscreen with MuJoCo (MUJOCO_GL=egl) in a pose or mid-behavior."""
    import numpy as np

    from kuri_customizer.robot.render import render_pose, save_png

    if out.suffix.lower() != ".png":
        raise ValidationError(f"--output {out}: expected a file name ending in .png")
    if time_s is not None and not (math.isfinite(time_s) and time_s >= 0):
        raise ValidationError(f"--time {time_s}: expected seconds >= 0")
    q = None
    if pose is not None:
        try:
            q = np.array([float(x) for x in pose.split(",")])
        except ValueError as exc:
            raise ValidationError(
                f"--pose {pose!r}: expected three numbers PAN,TILT,EYELIDS"
            ) from exc
        if q.shape != (3,):
            raise ValidationError(f"--pose {pose!r}: expected three numbers PAN,TILT,EYELIDS")
    visual, _auditory, kinetic, _labels = (
        _resolve_play(ids, None, None, data_dir) if ids else (None, None, None, [])
    )
    if kinetic is not None and q is None:
        from kuri_customizer.robot.check import executed_pose_at

        t = kinetic.duration_s / 2 if time_s is None else time_s
        q = executed_pose_at(kinetic, t)
    frame = None
    if visual is not None:
        t = visual.duration_s / 2 if time_s is None else time_s
        frame = visual.frames[int(t * visual.fps) % len(visual.frames)]
    save_png(render_pose(q, width=width, height=height, screen_image=frame), out)
    typer.echo(f"wrote {out}")
