"""Benchmark the ROS 2 path: a bundle through real middleware onto the simulated Kuri.

    .venv/bin/python benchmarks/bench_ros2.py            # 60 latency probes, 3 playbacks a signal
    .venv/bin/python benchmarks/bench_ros2.py --quick    # 20 probes, 1 playback a signal

Loopback only: every process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, the shipped Fast DDS
profile (127.0.0.1 only) and a private ROS_DOMAIN_ID; the bound sockets of all processes are
checked (and printed) before any number is taken.

1. End-to-end latency: this process publishes a one-point JointTrajectory stamped "now" to the
   served robot (``kuri-customizer robot serve --ros2``) and waits for the first
   sensor_msgs/JointState whose stamp is at or after it (the first tick executing it): publish
   → JointState echo, median / p95 / max.
2. Playbacks: ``kuri-customizer play --config BUNDLE --signal S --output ros2 --record`` as its
   own process, per signal of a bundle made from built-in behaviors. Tracking RMS per joint of
   the served /joint_states against the in-process player's executed trajectory (its
   ``--record``) and against the velocity-limited reference, on the trajectory's time axis;
   JointState and image rates as received, against 30 Hz and the animation's rate; the sound's
   start to the served robot's first joint tick of the movement. Each play process's sockets
   are checked while it plays.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kuri_customizer.export.ros2_output import (  # noqa: E402
    Ros2Node,
    loopback_environment,
    process_sockets,
    stamp,
    stamp_seconds,
)
from kuri_customizer.library.records import Behavior  # noqa: E402
from kuri_customizer.names import BehaviorRef  # noqa: E402

SIGNALS: dict[str, dict[str, str | None]] = {
    # feasible movement, 24 fps animation, a sound
    "idle": {"visual": "visual:12", "auditory": "auditory:5", "kinetic": "kinetic:83"},
    # a movement over the speed limits (the robot lags at its limits), 24 fps animation
    "searching": {"visual": "visual:3", "auditory": None, "kinetic": "kinetic:1337"},
}
LABELS = ("pan", "tilt", "eyelids")


class BuiltinLibrary:
    """The bundle exporter's library interface over the built-in sources (no catalog build)."""

    version = "builtin"

    def get(self, ref: Any) -> Behavior:
        r = BehaviorRef.parse(ref)
        return Behavior(ref=r, name=str(r), tags=(), description="", source="builtin")

    def load(self, ref: Any) -> Any:
        from kuri_customizer.robot.behaviors import load_ref

        return load_ref(ref)


def make_bundle(root: Path) -> Path:
    from kuri_customizer.export.bundle import export_bundle
    from kuri_customizer.store import Store

    home = root / "home"
    with Store.open(home) as store:
        for signal, per in SIGNALS.items():
            for modality, ref in per.items():
                store.finalize("bench", signal, modality, ref)
    return export_bundle(home, "bench", root / "bundle", library=BuiltinLibrary())


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a running process (``/proc/<pid>/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Listener:
    """/joint_states, the head trajectories' stamps and the images, as this process gets them."""

    def __init__(self, domain: int) -> None:
        self.node = Ros2Node("kuri_bench", domain_id=domain, spin=True)
        ros = self.ros = self.node.ros
        self.lock = threading.Lock()
        self.states: list[tuple[float, float, list[float]]] = []
        self.trajectories: list[float] = []
        self.images: list[float] = []
        n = self.node.node
        n.create_subscription(ros.JointState, "joint_states", self._state, self.node.qos())
        n.create_subscription(ros.Image, "chest_screen/image", self._image, self.node.qos())
        n.create_subscription(
            ros.JointTrajectory,
            "head_controller/joint_trajectory",
            self._trajectory,
            self.node.qos(latched=True, depth=1),
        )
        self.pub = n.create_publisher(
            ros.JointTrajectory,
            "head_controller/joint_trajectory",
            self.node.qos(latched=True, depth=1),
        )
        self.pub_lids = n.create_publisher(
            ros.JointTrajectory,
            "eyelids_controller/joint_trajectory",
            self.node.qos(latched=True, depth=1),
        )

    def _state(self, msg: Any) -> None:
        with self.lock:
            self.states.append((stamp_seconds(msg.header.stamp), time.time(), list(msg.position)))

    def _image(self, msg: Any) -> None:
        with self.lock:
            self.images.append(time.time())

    def _trajectory(self, msg: Any) -> None:
        with self.lock:
            self.trajectories.append(stamp_seconds(msg.header.stamp))

    def close(self) -> None:
        self.node.close()


def wait_until(cond: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise SystemExit(f"bench_ros2: {what} within {timeout_s} s")
        time.sleep(0.01)


def bench_latency(lis: Listener, probes: int) -> list[float]:
    """Publish → first JointState at or after the trajectory's stamp, seconds."""
    ros = lis.ros
    lat = []
    for i in range(probes):
        with lis.lock:
            n0 = len(lis.states)
        msg = ros.JointTrajectory()
        msg.joint_names = ["head_1_joint", "head_2_joint"]
        target = 0.2 if i % 2 == 0 else -0.2
        msg.points = [
            ros.JointTrajectoryPoint(
                positions=[target, 0.0],
                velocities=[0.0, 0.0],
                time_from_start=ros.Duration(sec=0, nanosec=200_000_000),
            )
        ]
        t_pub = time.time()
        msg.header.stamp = stamp(ros, t_pub)
        lis.pub.publish(msg)

        def echoed(t_pub: float = t_pub, n0: int = n0) -> bool:
            with lis.lock:
                return any(s >= t_pub - 1e-6 for s, _r, _q in lis.states[n0:])

        wait_until(echoed, 5.0, "no JointState echo")
        with lis.lock:
            recv = next(r for s, r, _q in lis.states[n0:] if s >= t_pub - 1e-6)
        lat.append(recv - t_pub)
        time.sleep(0.25)
    return lat


def home(lis: Listener) -> None:
    """Send the served head to the neutral pose and give it a second to get there."""
    from kuri_customizer.library.records import JOINT_NEUTRAL

    ros = lis.ros
    for topic_pub, names, cols in (
        (lis.pub, ["head_1_joint", "head_2_joint"], (0, 1)),
        (lis.pub_lids, ["eyelids_joint"], (2,)),
    ):
        msg = ros.JointTrajectory()
        msg.header.stamp = stamp(ros, time.time())
        msg.joint_names = names
        msg.points = [
            ros.JointTrajectoryPoint(
                positions=[float(JOINT_NEUTRAL[c]) for c in cols],
                velocities=[0.0] * len(cols),
                time_from_start=ros.Duration(sec=0, nanosec=500_000_000),
            )
        ]
        topic_pub.publish(msg)
    time.sleep(1.5)


def bench_playback(
    lis: Listener, bundle: Path, signal: str, env: dict[str, str], tmp: Path, run: int
) -> dict[str, Any]:
    from kuri_customizer.export.bundle import load_bundle_signal
    from kuri_customizer.robot.trajectory import resample, velocity_limited

    rec = tmp / f"{signal}-{run}.npz"
    home(lis)  # the in-process player's backend starts at neutral: so does the served head
    with lis.lock:
        n_traj, n_img = len(lis.trajectories), len(lis.images)
    t0, c0 = time.perf_counter(), time.process_time()
    kids0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.Popen(
        [sys.executable, "-m", "kuri_customizer", "play", "--config", str(bundle)]
        + ["--signal", signal, "--output", "ros2", "--json", "--record", str(rec)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # While it plays: its sockets too are all on 127.0.0.1.
    wait_until(lambda: len(lis.trajectories) > n_traj, 60, "play sent no trajectory")
    bad = [x for x in process_sockets(proc.pid) if x[:2] != ("udp", "127.0.0.1")]
    if bad:
        proc.kill()
        raise SystemExit(f"bench_ros2: play holds sockets outside 127.0.0.1: {bad}")
    out, err = proc.communicate(timeout=120)
    wall = time.perf_counter() - t0
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)  # the play process, now waited for
    play_cpu = (kids.ru_utime - kids0.ru_utime) + (kids.ru_stime - kids0.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"bench_ros2: play failed: {err[-2000:]}")
    played = json.loads(out)
    time.sleep(0.5)  # the last joint states arrive
    with lis.lock:
        start = lis.trajectories[n_traj]
        images = np.array(lis.images[n_img:])
        states = [(s, q) for s, _r, q in lis.states if s >= start - 1e-6]
    r = np.load(rec)
    jt, executed = r["joint_t"], r["executed"]
    t = np.array([s for s, _ in states]) - start
    q = np.array([q for _, q in states]).reshape(-1, 3)
    keep = t <= jt[-1] + 1e-6
    t, q = t[keep], q[keep]
    inproc = np.column_stack([np.interp(t, jt, executed[:, j]) for j in range(3)])
    visual, _aud, kinetic = load_bundle_signal(bundle, signal)
    assert kinetic is not None and visual is not None
    kt, kq = resample(kinetic)
    ref = velocity_limited(kt, kq)
    refq = np.column_stack([np.interp(t, kt, ref[:, j]) for j in range(3)])
    return {
        "rms_inproc": np.sqrt(np.mean((q - inproc) ** 2, axis=0)),
        "rms_ref": np.sqrt(np.mean((q - refq) ** 2, axis=0)),
        "states": len(t),
        "joint_rate": (len(t) - 1) / (t[-1] - t[0]),
        "image_rate": (len(images) - 1) / (images[-1] - images[0]),
        "animation_rate": max(float(visual.fps), 15.0),
        "images": len(images),
        "frames_played": played["frames"],
        "wall_s": wall,
        "play_cpu_s": play_cpu,
        "bench_cpu_s": time.process_time() - c0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 probes, 1 playback a signal")
    args = parser.parse_args()
    probes, runs = (20, 1) if args.quick else (60, 3)
    domain = 30 + os.getpid() % 190
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ROS_", "FAST", "RMW_"))}
    env.update(loopback_environment(domain))
    env.update(MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = str(REPO)
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        os.environ[key] = env[key]
    print(f"load average at start: {Path('/proc/loadavg').read_text().split()[:3]}")
    print(f"ROS_DOMAIN_ID={domain}, loopback profile, {probes} probes, {runs} playbacks a signal")
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        bundle = make_bundle(tmp)
        serve_log = (tmp / "serve.err").open("w")
        serve = subprocess.Popen(
            [sys.executable, "-m", "kuri_customizer", "robot", "serve", "--ros2", "--json"],
            env=env,
            stdout=subprocess.PIPE,
            stderr=serve_log,
            text=True,
        )
        lis = None
        try:
            wait_until(
                lambda: "serving" in (tmp / "serve.err").read_text(), 60, "robot serve not up"
            )
            lis = Listener(domain)
            wait_until(lambda: len(lis.states) > 10, 30, "no /joint_states")
            socks = {
                "serve": process_sockets(serve.pid),
                "bench": process_sockets(os.getpid()),
            }
            bad = [(n, s) for n, ss in socks.items() for s in ss if s[:2] != ("udp", "127.0.0.1")]
            print(
                "sockets: "
                + ", ".join(f"{n} {len(ss)} UDP on 127.0.0.1" for n, ss in socks.items())
                + (f"; NOT LOOPBACK: {bad}" if bad else "")
            )
            if bad:
                raise SystemExit("bench_ros2: a socket outside 127.0.0.1; stopping")
            serve_cpu0, t0 = cpu_s(serve.pid), time.perf_counter()
            lat = np.array(bench_latency(lis, probes)) * 1000
            lat_wall = time.perf_counter() - t0
            serve_cpu_lat = cpu_s(serve.pid) - serve_cpu0
            print(f"\n1. End-to-end latency, publish -> JointState echo ({probes} probes)")
            print(f"  {'ms':<22} {'median':>8} {'p95':>8} {'max':>8}")
            print(
                f"  {'latency':<22} {np.median(lat):8.2f} {np.percentile(lat, 95):8.2f} "
                f"{lat.max():8.2f}"
            )
            print(
                f"  serve CPU {serve_cpu_lat:.2f} s over {lat_wall:.1f} s wall "
                f"({serve_cpu_lat / lat_wall * 100:.0f}% of a core: MuJoCo at 30 Hz + middleware)"
            )
            results: dict[str, list[dict[str, Any]]] = {}
            serve_cpu0, t0 = cpu_s(serve.pid), time.perf_counter()
            for signal in SIGNALS:
                results[signal] = [
                    bench_playback(lis, bundle, signal, env, tmp, i) for i in range(runs)
                ]
            play_wall = time.perf_counter() - t0
            serve_cpu_play = cpu_s(serve.pid) - serve_cpu0
        finally:
            if lis is not None:
                lis.close()
            serve.terminate()
            out, _ = serve.communicate(timeout=30)
            serve_log.close()
        served = json.loads(out)
    print(f"\n2. Playbacks through ROS 2 (median of {runs} per signal)")
    print(
        f"  {'signal':<10} {'RMS vs in-process (pan tilt lids)':<34} {'RMS vs reference':<26} "
        f"{'js Hz':>6} {'img Hz':>7} {'anim Hz':>7} {'img/anim':>8} {'play wall s':>11} "
        f"{'play cpu s':>10}"
    )
    worst = np.zeros(3)
    for signal, rows in results.items():
        inproc = np.median([r["rms_inproc"] for r in rows], axis=0)
        ref = np.median([r["rms_ref"] for r in rows], axis=0)
        worst = np.maximum(worst, np.max([r["rms_inproc"] for r in rows], axis=0))
        js = np.median([r["joint_rate"] for r in rows])
        img = np.median([r["image_rate"] for r in rows])
        anim = rows[0]["animation_rate"]
        wall = np.median([r["wall_s"] for r in rows])
        cpu = np.median([r["play_cpu_s"] for r in rows])
        print(
            f"  {signal:<10} {' '.join(f'{x:.4f}' for x in inproc):<34} "
            f"{' '.join(f'{x:.4f}' for x in ref):<26} {js:6.2f} {img:7.2f} {anim:7.1f} "
            f"{img / anim:8.3f} {wall:11.2f} {cpu:10.2f}"
        )
    print(f"  worst run RMS vs in-process: {' '.join(f'{x:.4f}' for x in worst)} (aim <= 0.03 rad)")
    print(
        "  play wall / cpu s: the play process from start to exit (imports, discovery, the 5 s "
        "playback, the MuJoCo head beside it)"
    )
    print(
        f"  serve CPU {serve_cpu_play:.2f} s over {play_wall:.1f} s wall "
        f"({serve_cpu_play / play_wall * 100:.0f}% of a core)"
    )
    delays = np.array(served["sound_to_first_tick_s"]) * 1000
    print(
        f"\n3. Sound start -> served robot's first joint tick ({len(delays)} playbacks with sound)"
    )
    if len(delays):
        print(
            f"  tick time - sound start: median {np.median(delays):.2f} ms, largest "
            f"|delay| {np.abs(delays).max():.2f} ms (bound 50 ms; negative: the tick came first)"
        )
    played_frames = sum(r["frames_played"] for rows in results.values() for r in rows)
    print(
        f"\nserve totals: {served['trajectories']} trajectories, {served['joint_states']} joint "
        f"states, {served['images']} images of {played_frames} frames played, "
        f"{served['sound_starts']} sound starts"
    )
    print(
        "  (img Hz above: as this benchmark's own listener received them; under load its Python "
        "callbacks can fall behind a reliable depth-10 reader and miss a few)"
    )
    print(f"load average at end: {Path('/proc/loadavg').read_text().split()[:3]}")


if __name__ == "__main__":
    main()
