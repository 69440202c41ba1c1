"""Benchmark the simulated Kuri: tracking over the study's movements, backend agreement, timing.

    .venv/bin/python benchmarks/bench_robot.py            # all 2,125 movements, 5 s playbacks
    .venv/bin/python benchmarks/bench_robot.py --quick    # every 24th movement, 2 s playbacks
    .venv/bin/python benchmarks/bench_robot.py --timing-only  # only section 3

1. Tracking: every built-in kinetic behavior on MuJoCo and on pybullet, faster than real time;
   RMS per joint of executed vs velocity-limited reference (all) and vs commanded (feasible).
2. Agreement: RMS per joint between the two backends' executed trajectories.
3. Playback timing from recorded real-time runs (visual + auditory + kinetic), with the sound
   played by SpeakerOutput on an ALSA null device (a subprocess with its own HOME/.asoundrc),
   with the second core idle and busy.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kuri_customizer.library.builtin.kinetic import KineticSource  # noqa: E402
from kuri_customizer.robot.backends import BACKENDS, make_backend  # noqa: E402
from kuri_customizer.robot.check import (  # noqa: E402
    AGREEMENT_BOUND,
    REFERENCE_BOUND,
    judge,
    track,
)
from kuri_customizer.robot.trajectory import feasibility, rms  # noqa: E402

LABELS = ("pan", "tilt", "eyelids")


def _row(label: str, values: np.ndarray, bound: float) -> str:
    cells = " ".join(f"{v:9.5f}" for v in values)
    return f"  {label:<30} {cells}   {values.max() / bound:6.2f}"


def bench_tracking(ids: list[int]) -> dict[str, list[np.ndarray]]:
    """Track ``ids`` on both backends; print the table; return executed trajectories."""
    src = KineticSource()
    entries = src.entries()
    data = [src.load(entries[i].recipe) for i in ids]
    feas = [feasibility(d) for d in data]
    executed: dict[str, list[np.ndarray]] = {}
    print(
        f"\n1. Tracking: {len(ids)} study movements, {sum(not f.feasible for f in feas)} over the limits"
    )
    print(f"  {'rad RMS per joint':<30} {'pan':>9} {'tilt':>9} {'eyelids':>9}   max/bound")
    for name in BACKENDS:
        sim = make_backend(name)
        t0 = time.perf_counter()
        runs = [track(sim, d) for d in data]
        elapsed = time.perf_counter() - t0
        sim.close()
        executed[name] = [r.executed for r in runs]
        checks = [judge(r, f) for r, f in zip(runs, feas, strict=True)]
        ref = np.array([c.rms_reference for c in checks])
        cmd = np.array([c.rms_commanded for c in checks if c.feasible]).reshape(-1, 3)
        within = sum(c.within_bounds for c in checks)
        sim_s = sum(float(r.times[-1]) for r in runs)
        print(
            f" {name}: {within}/{len(checks)} within {REFERENCE_BOUND} rad; "
            f"{elapsed / len(ids) * 1000:.1f} ms per 5 s movement ({sim_s / elapsed:.0f}x real time)"
        )
        print(_row("vs reference, median", np.median(ref, axis=0), REFERENCE_BOUND))
        print(_row("vs reference, p95", np.percentile(ref, 95, axis=0), REFERENCE_BOUND))
        print(_row("vs reference, max", ref.max(axis=0), REFERENCE_BOUND))
        top = np.max([c.max_speed_executed for c in checks], axis=0)
        print(
            f"  {'max executed speed (rad/s)':<30} "
            + " ".join(f"{v:9.3f}" for v in top)
            + "   limits 2, 2, 10"
        )
        if len(cmd):
            print(_row("vs commanded (feasible), median", np.median(cmd, axis=0), REFERENCE_BOUND))
            print(_row("vs commanded (feasible), max", cmd.max(axis=0), REFERENCE_BOUND))
    return executed


def bench_agreement(executed: dict[str, list[np.ndarray]]) -> None:
    a, b = (executed[n] for n in BACKENDS)
    diff = np.array([rms(x, y) for x, y in zip(a, b, strict=True)])
    within = int((diff <= AGREEMENT_BOUND).all(axis=1).sum())
    print(
        f"\n2. Agreement {BACKENDS[0]} vs {BACKENDS[1]}: {within}/{len(diff)} within {AGREEMENT_BOUND} rad"
    )
    print(f"  {'rad RMS per joint':<30} {'pan':>9} {'tilt':>9} {'eyelids':>9}   max/bound")
    print(_row("median", np.median(diff, axis=0), AGREEMENT_BOUND))
    print(_row("p95", np.percentile(diff, 95, axis=0), AGREEMENT_BOUND))
    print(_row("max", diff.max(axis=0), AGREEMENT_BOUND))


TIMING_WORKER = r"""
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from kuri_customizer.library.builtin.kinetic import KineticSource
from kuri_customizer.library.records import AuditoryData, VisualData
from kuri_customizer.robot.player import SignalPlayer
from kuri_customizer.robot.recorder import RecorderOutput, load_recording
from kuri_customizer.robot.speaker import SpeakerOutput

seconds, out = float(sys.argv[2]), sys.argv[3]
src = KineticSource()
kin = src.load(src.entries()[1337].recipe)
if seconds < kin.duration_s:
    keep = kin.t <= seconds + 1e-9
    kin = type(kin)(trajectory=kin.trajectory[keep], rate=kin.rate, times=kin.t[keep])
frames = np.zeros((int(24 * seconds), 64, 64, 3), np.uint8)
vis = VisualData(frames=frames, fps=24.0)
snd = AuditoryData(np.zeros(int(44100 * seconds), np.float32), 44100)
rec, spk = RecorderOutput(out), SpeakerOutput()
player = SignalPlayer("mujoco", [rec, spk], realtime=True)
player.play(vis, snd, kin)
player.wait()
player.close()
z = load_recording(out)
jt, ft = z["joint_t"], z["frame_t"]
print(json.dumps({
    **rec.timing(),
    "speaker": spk.available,
    "joint_late_p95_ms": float(np.percentile(jt - np.arange(len(jt)) / 30.0, 95) * 1000),
    "frame_late_p95_ms": float(np.percentile(ft - np.arange(len(ft)) / 24.0, 95) * 1000),
    "sound_start_ms": float(z["sound_start_t"][0] * 1000),
}))
"""


def _busy_core(seconds: float) -> subprocess.Popen:
    code = f"import time\nend = time.time() + {seconds}\nwhile time.time() < end: pass\n"
    return subprocess.Popen([sys.executable, "-c", code])


def bench_timing(seconds: float, repeats: int) -> None:
    repo = str(Path(__file__).resolve().parent.parent)
    results: dict[str, list[dict]] = {"idle": [], "busy": []}
    with tempfile.TemporaryDirectory() as tmp:
        home = Path(tmp) / "home"
        home.mkdir()
        (home / ".asoundrc").write_text("pcm.!default { type null }\n")
        env = dict(os.environ, HOME=str(home), MUJOCO_GL="egl")
        for mode in ("idle", "busy"):
            for i in range(repeats):
                hog = _busy_core(seconds + 5) if mode == "busy" else None
                try:
                    out = Path(tmp) / f"{mode}{i}.npz"
                    proc = subprocess.run(
                        [sys.executable, "-c", TIMING_WORKER, repo, str(seconds), str(out)],
                        env=env,
                        capture_output=True,
                        text=True,
                        timeout=seconds + 60,
                    )
                finally:
                    if hog is not None:
                        hog.kill()
                        hog.wait()
                if proc.returncode != 0:
                    print(proc.stderr[-2000:])
                    raise SystemExit("timing worker failed")
                results[mode].append(json.loads(proc.stdout.strip().splitlines()[-1]))
    print(
        f"\n3. Playback timing: {seconds:g} s visual+auditory+kinetic, {repeats} runs each, medians"
    )
    print(f"  {'':<26} {'idle':>10} {'busy core':>10} {'busy/idle':>10}")
    keys = (
        ("joint rate (Hz)", "joint_rate_hz", 1.0),
        ("frame rate (Hz)", "frame_rate_hz", 1.0),
        ("start skew (ms)", "start_skew_s", 1000.0),
        ("sound start (ms)", "sound_start_ms", 1.0),
        ("joint lateness p95 (ms)", "joint_late_p95_ms", 1.0),
        ("frame lateness p95 (ms)", "frame_late_p95_ms", 1.0),
        ("joint jitter p95 (ms)", "joint_jitter_s", 1000.0),
    )
    for label, key, scale in keys:
        idle = float(np.median([r[key] for r in results["idle"]])) * scale
        busy = float(np.median([r[key] for r in results["busy"]])) * scale
        ratio = busy / idle if idle else float("nan")
        print(f"  {label:<26} {idle:10.3f} {busy:10.3f} {ratio:10.2f}")
    worst = max(r["start_skew_s"] for rs in results.values() for r in rs) * 1000
    speaker = all(r["speaker"] for rs in results.values() for r in rs)
    print(f"  worst start skew {worst:.2f} ms (bound 50 ms); sound via SpeakerOutput: {speaker}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a subset and short playbacks")
    parser.add_argument("--timing-only", action="store_true", help="only the playback timing")
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    ids = list(range(0, 2125, 24)) if args.quick else list(range(2125))
    load = os.getloadavg()
    print(f"machine: {os.cpu_count()} CPUs, load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    if not args.timing_only:
        executed = bench_tracking(ids)
        bench_agreement(executed)
    bench_timing(2.0 if args.quick else 5.0, 1 if args.quick else 3)


if __name__ == "__main__":
    main()
