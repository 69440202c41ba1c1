"""The deployment example runs: plays idle, switches to searching on a state change."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_state_loop_example(bundle: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run(
        [sys.executable, str(REPO / "examples/08_deployment/01_state_loop.py"), str(bundle)]
        + ["--ros", "--dry-run"],
        input="searching\nnonsense\n",
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "playing idle" in proc.stderr and "playing searching" in proc.stderr
    assert "unknown signal 'nonsense'" in proc.stderr
    goals = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith('{"action"')]
    assert {g["action"] for g in goals} == {
        "head_controller/follow_joint_trajectory",
        "eyelids_controller/follow_joint_trajectory",
    }
