"""Local sound: plays on an ALSA null device, and warns once (never crashes or hangs) without one.

Each case runs in a subprocess whose HOME holds its own ``.asoundrc`` (ALSA reads it once per
process); nothing outside the temp folder is touched.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("simpleaudio", reason="simpleaudio is not installed (pip install simpleaudio)")

SCRIPT = r"""
import json, time, warnings
import numpy as np
from kuri_customizer.library.records import AuditoryData, KineticData
from kuri_customizer.robot.player import SignalPlayer
from kuri_customizer.robot.recorder import RecorderOutput
from kuri_customizer.robot.speaker import SpeakerOutput

snd = AuditoryData(np.zeros(4410, np.float32), 44100)
kin = KineticData(np.zeros((5, 3)) + [0, 0, 0.1], rate=10.0)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    rec, spk = RecorderOutput(), SpeakerOutput(open_timeout_s=2.0)
    player = SignalPlayer("mujoco", [rec, spk], realtime=True)
    t0 = time.perf_counter()
    for _ in range(2):
        player.play(auditory=snd, kinetic=kin)
        assert player.wait(10)
    wall = time.perf_counter() - t0
    player.close()
print(json.dumps({
    "available": spk.available,
    "warnings": [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)],
    "sound_start_t": rec.sound_start_t,
    "joint_t0": rec.joint_t[0],
    "reason": player.last_reason,
    "wall": wall,
}))
"""


def run_with_asoundrc(tmp_path: Path, asoundrc: str) -> dict:
    home = tmp_path / "home"
    home.mkdir()
    (home / ".asoundrc").write_text(asoundrc)
    env = dict(os.environ, HOME=str(home), MUJOCO_GL="egl")
    env.pop("XDG_RUNTIME_DIR", None)
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_sound_plays_on_a_null_device(tmp_path: Path) -> None:
    out = run_with_asoundrc(tmp_path, "pcm.!default { type null }\n")
    assert out["available"] is True and out["warnings"] == []
    assert out["reason"] == "finished"
    start = out["sound_start_t"][0]  # the sink's own report, close to the motion's start
    assert start is not None and abs(start - out["joint_t0"]) <= 0.05


def test_no_sound_device_warns_once_and_continues(tmp_path: Path) -> None:
    out = run_with_asoundrc(
        tmp_path, "pcm.!default { type hw card 99 }\nctl.!default { type hw card 99 }\n"
    )
    assert out["available"] is False
    assert len(out["warnings"]) == 1 and "no local sound device" in out["warnings"][0]
    assert out["reason"] == "finished"
    assert all(v != v for v in out["sound_start_t"])  # NaN: no sink reported a start
    assert out["wall"] < 5.0  # two 0.4 s playbacks: nothing hung


def test_a_stuck_device_does_not_hang(monkeypatch: pytest.MonkeyPatch) -> None:
    import threading
    import time
    import types
    import warnings

    import numpy as np

    from kuri_customizer.library.records import AuditoryData
    from kuri_customizer.robot import speaker

    release = threading.Event()
    fake = types.ModuleType("simpleaudio")
    fake.play_buffer = lambda *args: release.wait(10)  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "simpleaudio", fake)
    monkeypatch.setattr(speaker, "_warned", False)
    out = speaker.SpeakerOutput(open_timeout_s=0.2)
    snd = AuditoryData(np.zeros(100, np.float32), 8000)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        assert out.on_sound(0.0, snd) is None
        assert out.on_sound(1.0, snd) is None  # known bad: skipped at once, no second warning
        elapsed = time.perf_counter() - t0
    release.set()
    assert elapsed < 1.0 and out.available is False
    assert [str(w.message) for w in caught] == [
        "no local sound device (timed out); continuing without sound"
    ]
