"""export → validate → play headless (recorded, plus the ROS dry-run) → import-signals."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.export.bundle import load_bundle_signal
from kuri_customizer.export.ros_output import build_goals, ros_output_for_bundle
from kuri_customizer.export.userdata import import_signals
from kuri_customizer.export.validate import validate_bundle
from kuri_customizer.store import Store

player_mod = pytest.importorskip(
    "kuri_customizer.robot.player", reason="needs the robot layer's SignalPlayer"
)
recorder_mod = pytest.importorskip("kuri_customizer.robot.recorder")


@pytest.mark.parametrize("backend", ["mujoco"])
def test_bundle_plays_and_comes_back(bundle: Path, tmp_path: Path, backend: str) -> None:
    assert not [p for p in validate_bundle(bundle) if p.is_error]
    visual, auditory, kinetic = load_bundle_signal(bundle, "idle")
    assert visual is not None and auditory is not None and kinetic is not None
    recorder = recorder_mod.RecorderOutput()
    buf = io.StringIO()
    ros, *_ = ros_output_for_bundle(bundle, "idle", dry_run=True, serve_screen=False, stream=buf)
    player = player_mod.SignalPlayer(backend=backend, outputs=[recorder, ros], realtime=False)
    try:
        player.play(visual=visual, auditory=auditory, kinetic=kinetic)
        assert player.wait(timeout=60)
    finally:
        player.close()
    rec = recorder.arrays()
    assert str(rec["stop_reason"]) == "finished"
    # The movement commanded is the bundle's, on its own timing.
    for j in range(3):
        expected = np.interp(rec["joint_t"], kinetic.t, kinetic.trajectory[:, j])
        np.testing.assert_allclose(rec["commanded"][:, j], expected, atol=2e-2)
    assert np.ptp(rec["executed"][:, 0]) > 0.1  # the simulated head really moved
    assert set(rec["frame_index"].tolist()) == set(range(len(visual.frames)))
    assert len(rec["sound_request_t"]) == 1
    goals = [json.loads(x) for x in buf.getvalue().splitlines()[:2]]
    assert goals == build_goals(kinetic)
    # And back into a store to continue editing.
    other = tmp_path / "again"
    import_signals(other, bundle, "alice")
    with Store.open(other) as store, Store.open(bundle.parent / "home") as orig:
        got, want = store.final_signals("alice"), orig.final_signals("alice")
        for signal, per in want.items():
            for modality, ref in per.items():
                assert got[signal][modality] == ref
