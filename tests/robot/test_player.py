"""The signal player: one clock, recorder timing, looping, stopping, threads, outputs."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.records import JOINT_NEUTRAL, AuditoryData, KineticData, VisualData
from kuri_customizer.robot.player import SignalPlayer
from kuri_customizer.robot.recorder import RecorderOutput, load_recording

SKEW_BOUND = 0.05


def movement(seconds: float = 1.0) -> KineticData:
    t = np.linspace(0, seconds, 11)
    traj = np.column_stack(
        [0.3 * np.sin(np.pi * t / seconds), -0.2 * t / seconds, np.full(11, 0.1)]
    )
    return KineticData(trajectory=traj, rate=10.0, times=t)


def animation(n: int = 12, fps: float = 24.0) -> VisualData:
    frames = np.zeros((n, 4, 4, 3), np.uint8)
    frames[:, 0, 0, 0] = np.arange(n)
    return VisualData(frames=frames, fps=fps)


def sound(seconds: float = 0.5) -> AuditoryData:
    return AuditoryData(waveform=np.zeros(int(8000 * seconds), np.float32), sample_rate=8000)


class ReportingSink(RecorderOutput):
    """A fake audio sink that reports a start 5 ms after the request."""

    def on_sound(self, t: float, snd: AuditoryData) -> float | None:
        super().on_sound(t, snd)
        return t + 0.005


def test_fast_playback_schedule_and_recording(tmp_path) -> None:
    rec = RecorderOutput(tmp_path / "run.npz")
    sink = ReportingSink()
    player = SignalPlayer("mujoco", [rec, sink], realtime=False)
    player.play(animation(), sound(), movement(1.0), info={"behaviors": ["test"]})
    assert player.wait(10) and not player.is_playing
    assert player.last_reason == "finished"
    z = load_recording(tmp_path / "run.npz")
    assert len(z["joint_t"]) == 31 and np.allclose(np.diff(z["joint_t"]), 1 / 30)
    assert len(z["frame_t"]) == 24  # 1 s at 24 fps; the 12-frame animation repeats
    assert z["frame_index"].tolist() == list(range(12)) * 2
    assert z["sound_request_t"].tolist() == [0.0]
    assert np.isclose(z["sound_start_t"][0], 0.005)  # the sink's report reached the recorder
    assert str(z["stop_reason"]) == "finished"
    assert np.abs(z["executed"] - z["commanded"]).max() < 0.01
    timing = rec.timing()
    assert timing["joint_rate_hz"] == pytest.approx(30.0)
    assert timing["frame_rate_hz"] == pytest.approx(24.0)
    assert timing["start_skew_s"] == pytest.approx(0.005)
    player.close()


def test_slow_animation_still_updates_at_15_fps() -> None:
    rec = RecorderOutput()
    player = SignalPlayer("mujoco", [rec], realtime=False)
    player.play(visual=animation(5, fps=5.0))  # 1 s at 5 fps
    player.wait(5)
    assert rec.timing()["frame_rate_hz"] == pytest.approx(15.0)
    assert rec.frame_index == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4]
    assert np.allclose(rec.commanded[-1], JOINT_NEUTRAL)  # no movement: neutral head
    player.close()


def _busy_core(seconds: float) -> subprocess.Popen:
    code = f"import time\nend = time.time() + {seconds}\nwhile time.time() < end: pass\n"
    return subprocess.Popen([sys.executable, "-c", code])


@pytest.mark.parametrize("busy", [False, True], ids=["idle", "busy-core"])
def test_realtime_timing(busy: bool) -> None:
    hog = _busy_core(3.0) if busy else None
    try:
        rec = RecorderOutput()
        player = SignalPlayer("mujoco", [rec, ReportingSink()], realtime=True)
        t0 = time.perf_counter()
        player.play(animation(), sound(), movement(1.0))
        assert player.wait(5)
        wall = time.perf_counter() - t0
        timing = rec.timing()
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    # Ticks and frames are scheduled on the absolute clock: late ones do not push the rest.
    # Bounds are loose because CI machines are shared; benchmarks/bench_robot.py has numbers.
    assert 0.95 < wall < 3.0
    assert len(rec.joint_t) == 31 and len(rec.frame_t) == 24
    late = np.array(rec.joint_t) - np.arange(31) / 30.0
    assert late.min() >= -1e-3 and np.median(late) < 0.03
    assert timing["joint_rate_hz"] == pytest.approx(30.0, rel=0.2)
    assert timing["frame_rate_hz"] == pytest.approx(24.0, rel=0.2)
    assert timing["start_skew_s"] <= SKEW_BOUND
    player.close()


def test_stop_midway_and_loop() -> None:
    rec = RecorderOutput()
    player = SignalPlayer("mujoco", [rec], realtime=True)
    t_play = time.perf_counter()
    player.play(kinetic=movement(1.0), loop=True)
    time.sleep(1.4)  # into the second cycle
    assert player.is_playing
    t0 = time.perf_counter()
    player.stop()
    assert time.perf_counter() - t0 < 1.0
    assert not player.is_playing and player.last_reason == "stopped"
    assert rec.stop_reason == "stopped"
    assert 1.0 < rec.joint_t[-1] <= t0 - t_play + 0.05  # looped, and no tick after the stop
    player.close()


def test_loop_cycles_in_fast_mode() -> None:
    rec = RecorderOutput()
    player = SignalPlayer("pybullet", [rec], realtime=False)
    player.play(kinetic=movement(1.0), auditory=sound(0.2), loop=True, cycles=3)
    assert player.wait(10)
    assert len(rec.joint_t) == 3 * 30 + 1
    assert rec.sound_request_t == [0.0, 1.0, 2.0]  # the sound restarts with every cycle
    assert np.allclose(np.diff(rec.joint_t), 1 / 30)
    player.close()


def test_fill_repeats_the_shorter_sound_and_movement_to_the_longest_part() -> None:
    rec = RecorderOutput()
    player = SignalPlayer("pybullet", [rec], realtime=False)
    player.play(animation(72, 24.0), sound(0.5), movement(1.0), fill=True)  # 3 s screen
    assert player.wait(10)
    assert rec.sound_request_t == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    q = np.array(rec.commanded)
    t = np.array(rec.joint_t)
    assert t[-1] == pytest.approx(3.0)
    for k in (1, 2):  # the movement starts again at 1 s and 2 s
        later = q[(t > k + 0.2) & (t < k + 0.6)]
        first = q[(t > 0.2) & (t < 0.6)]
        np.testing.assert_allclose(later, first, atol=1e-6)
    rec2 = RecorderOutput()
    player.remove_output(rec)
    player.add_output(rec2)
    player.play(animation(72, 24.0), sound(0.5), movement(1.0))  # without fill: once each
    assert player.wait(10)
    assert rec2.sound_request_t == [0.0]
    np.testing.assert_allclose(np.array(rec2.commanded)[-1], movement(1.0).trajectory[-1])
    player.close()


def test_at_least_loops_two_cycles_and_past_the_time() -> None:
    rec = RecorderOutput()
    player = SignalPlayer("pybullet", [rec], realtime=False)
    player.play(kinetic=movement(1.0), loop=True, at_least_s=3.5)
    assert player.wait(10) and player.last_reason == "finished"
    assert rec.joint_t[-1] == pytest.approx(4.0)
    player.play(kinetic=movement(2.0), loop=True, at_least_s=0.5)
    assert player.wait(10)
    assert rec.joint_t[-1] == pytest.approx(4.0)  # two cycles at the least
    player.close()


def test_play_from_another_thread_replaces_the_previous_playback() -> None:
    rec = RecorderOutput()
    player = SignalPlayer("mujoco", [rec], realtime=True)
    player.play(kinetic=movement(3.0))
    time.sleep(0.2)
    starts: list[dict] = []

    class StartSpy:
        def on_start(self, info: dict) -> None:
            starts.append(info)

    player.add_output(StartSpy())  # type: ignore[arg-type]
    worker = threading.Thread(target=lambda: player.play(kinetic=movement(0.5), info={"n": 2}))
    worker.start()  # as a viser GUI callback would
    worker.join(5)
    assert player.wait(5)
    assert [s.get("n") for s in starts] == [2]
    assert rec.stop_reason == "finished" and len(rec.joint_t) == 16
    player.close()


def test_broken_output_does_not_stop_the_playback() -> None:
    class Broken:
        def on_joints(self, *args: object) -> None:
            raise RuntimeError("boom")

    rec = RecorderOutput()
    player = SignalPlayer("mujoco", [Broken(), rec], realtime=False)  # type: ignore[list-item]
    with pytest.warns(RuntimeWarning, match="boom"):
        player.play(kinetic=movement(0.5))
        player.wait(5)
    assert len(rec.joint_t) == 16 and rec.stop_reason == "finished"
    player.remove_output(rec)
    player.play(kinetic=movement(0.5))
    player.wait(5)
    assert len(rec.joint_t) == 16  # no longer receives events
    player.close()


def test_bad_play_arguments() -> None:
    player = SignalPlayer("mujoco", realtime=False)
    with pytest.raises(ValidationError, match="nothing to play"):
        player.play()
    with pytest.raises(ValidationError, match="visual frames"):
        player.play(visual=VisualData(frames=np.zeros((2, 4, 4)), fps=10.0))
    with pytest.raises(ValidationError, match="expected shape"):
        player.play(kinetic=KineticData(trajectory=np.zeros((4, 2)), rate=10.0))
    with pytest.raises(ValidationError, match="cycles"):
        player.play(kinetic=movement(), loop=True, cycles=0)
    player.close()


def test_bad_recording_file(tmp_path) -> None:
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValidationError, match="x.npz"):
        load_recording(bad)
    other = tmp_path / "y.npz"
    np.savez(other, a=np.zeros(2))
    with pytest.raises(ValidationError, match="not a playback recording"):
        load_recording(other)
