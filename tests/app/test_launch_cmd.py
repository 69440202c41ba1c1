"""``kuri-customizer launch``: prints the URL, refuses bad options with one line."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from kuri_customizer.cli import main


def test_bad_backend_is_one_line_error(tmp_path: Path, capsys) -> None:
    code = main(["launch", "--backend", "bullet", "--no-open-browser", "--data-dir", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --backend") and "\n" not in err


def test_bad_shading_is_one_line_error(tmp_path: Path, capsys) -> None:
    code = main(["launch", "--shading", "flat", "--no-open-browser", "--data-dir", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --shading: unknown 'flat'") and "\n" not in err


def test_launch_help_lists_the_options(capsys) -> None:
    assert main(["launch", "--help"]) == 0
    out = capsys.readouterr().out
    for option in (
        "--user",
        "--host",
        "--port",
        "--data-dir",
        "--backend",
        "--speaker",
        "--shading",
    ):
        assert option in out
    assert "--open-browser" in out and "--no-open-browser" in out


@pytest.mark.slow
def test_launch_prints_the_url_and_serves(fresh_home: Path) -> None:
    env = dict(os.environ, MUJOCO_GL="egl")
    cmd = [sys.executable, "-m", "kuri_customizer", "launch", "--no-open-browser"]
    cmd += ["--port", "0", "--data-dir", str(fresh_home), "--user", "zoe"]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,
    )
    try:
        url = None
        end = time.monotonic() + 60
        assert proc.stdout is not None
        while time.monotonic() < end and url is None:
            line = proc.stdout.readline()
            if "running at" in line:
                url = line.split("running at", 1)[1].strip()
        assert url is not None and url.startswith("http://127.0.0.1:")
        import urllib.request

        with urllib.request.urlopen(url, timeout=10) as resp:
            assert resp.status == 200 and b"<html" in resp.read().lower()
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
