"""The tracebacks, hangs and accepted bad input of the second red-team pass (issue 15), each
as the command a user runs: one ``error:`` line, a non-zero exit, nothing stored lost."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer import paths
from kuri_customizer.export.bundle import write_bundle_files
from kuri_customizer.export.tampered import base_files, make_corpus
from kuri_customizer.store import Store

EXE = Path(sys.executable).with_name("kuri-customizer")


def cli(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "200"}
    return subprocess.run(
        [str(EXE), *args], capture_output=True, text=True, timeout=timeout, env=env
    )


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert proc.returncode not in (0, None), proc.stdout
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


def _kinetic_files(folder: Path, n: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    t = np.linspace(0.0, 3.0, 31)
    for i in range(n):
        rows = ["time,pan,tilt,eyelids"] + [
            f"{x:.3f},{0.2 * np.sin(x + i):.4f},{-0.1 * np.sin(x):.4f},0.1" for x in t
        ]
        (folder / f"m{i:03d}.csv").write_text("\n".join(rows) + "\n")
    return folder


def test_library_show_huge_id_is_one_line(tmp_path: Path) -> None:
    line = one_error_line(
        cli("library", "show", "kinetic:99999999999999999999999999", "--data-dir", str(tmp_path))
    )
    assert "too large" in line


def test_signals_set_refuses_an_unknown_collection(tmp_path: Path) -> None:
    home = tmp_path / "home"
    line = one_error_line(
        cli("signals", "set", "--user", "alice", "--signal", "idle", "--auditory",
            "study/auditory:1", "--data-dir", str(home))
    )  # fmt: skip
    assert "'study'" in line and "import" in line
    with Store.open(home) as store:
        assert [u.name for u in store.list_users()] == []  # nothing was finalized


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_import_timeout_must_be_positive(tmp_path: Path, value: str) -> None:
    src = _kinetic_files(tmp_path / "src", 1)
    line = one_error_line(
        cli("library", "import", str(src), "-m", "kinetic", "-c", "x", f"--timeout={value}",
            "--data-dir", str(tmp_path / "home"))
    )  # fmt: skip
    assert "--timeout" in line


def test_train_unknown_method_is_blamed_on_the_method(tmp_path: Path) -> None:
    line = one_error_line(cli("train", "--method", "bogus", "--data-dir", str(tmp_path)))
    assert "--method" in line and "bogus" in line and "--study" not in line


@pytest.mark.parametrize("sub", ["", "cache"])
def test_import_from_inside_the_data_dir_is_refused(tmp_path: Path, sub: str) -> None:
    home = tmp_path / "home"
    Store.open(home).close()
    (home / "cache").mkdir(exist_ok=True)
    line = one_error_line(
        cli("library", "import", str(home / sub), "-m", "kinetic", "-c", "x",
            "--data-dir", str(home))
    )  # fmt: skip
    assert "inside the data directory" in line


def test_import_of_a_folder_holding_the_data_dir_skips_its_files(tmp_path: Path) -> None:
    from kuri_customizer.library import open_library
    from kuri_customizer.library.importers import import_collection

    src = _kinetic_files(tmp_path / "src", 3)
    home = src / "home"
    _kinetic_files(home / "exports", 2)  # would be imported, were the data dir not skipped
    lib = open_library(home, build=False, progress=False)
    try:
        report = import_collection(lib, src, modality="kinetic", collection="mine")
    finally:
        lib.close()
    assert len(report.imported) == 3


def test_killed_import_leaves_the_collection_incomplete(tmp_path: Path) -> None:
    src = _kinetic_files(tmp_path / "src", 200)
    home = tmp_path / "home"
    Store.open(home).close()
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    script = (  # the import of `library import`, without building the builtin library first
        "import sys; from pathlib import Path\n"
        "from kuri_customizer.library import open_library\n"
        "from kuri_customizer.library.importers import import_collection\n"
        "lib = open_library(Path(sys.argv[1]), build=False, progress=False)\n"
        "import_collection(lib, sys.argv[2], modality='kinetic', collection='mine')\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", script, str(home), str(src)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True,
    )  # fmt: skip
    db = paths.database_path(home)
    seen = None
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and child.poll() is None:
            try:
                conn = sqlite3.connect(db, timeout=1)
                row = conn.execute(
                    "SELECT complete FROM lib_sources WHERE collection='mine'"
                ).fetchone()
                conn.close()
            except sqlite3.Error:
                row = None
            if row is not None:  # the records are committed: the thumbnails are under way
                with contextlib.suppress(ProcessLookupError):  # the import and its decoder
                    os.killpg(child.pid, signal.SIGKILL)
                seen = row
                break
            time.sleep(0.005)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(child.pid, signal.SIGKILL)
        child.wait()
    if seen is None:
        pytest.fail("the import finished before its records could be seen (machine too fast?)")
    conn = sqlite3.connect(db)
    (complete,) = conn.execute(
        "SELECT complete FROM lib_sources WHERE collection='mine'"
    ).fetchone()
    conn.close()
    assert seen == (0,) and complete == 0


def test_unbindable_or_unresolvable_host_exits_within_5s(tmp_path: Path) -> None:
    for host in ("192.0.2.1", "no-such-host.invalid"):
        t0 = time.monotonic()
        line = one_error_line(
            cli("launch", "--host", host, "--port", "18990", "--no-open-browser",
                "--data-dir", str(tmp_path / "home"), timeout=30)
        )  # fmt: skip
        assert time.monotonic() - t0 < 5.0
        assert host in line


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return {c.name: c for c in make_corpus(tmp_path_factory.mktemp("tampered"))}


@pytest.mark.parametrize(
    ("case", "text"),
    [("movement-csv-symlink-loop", "symlink loop"), ("movement-csv-is-a-fifo", "not a regular")],
)
def test_play_and_validate_refuse_loops_and_fifos_by_name(
    corpus: dict, case: str, text: str
) -> None:
    path = str(corpus[case].path)
    line = one_error_line(cli("play", "--config", path, "--signal", "idle", "--fast", timeout=60))
    assert "movement.csv" in line and text in line
    proc = cli("validate", path, timeout=60)
    assert proc.returncode == 2 and "movement.csv" in proc.stderr and text in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_bundle_permissions_follow_the_umask(tmp_path: Path, umask: int) -> None:
    old = os.umask(umask)
    try:
        folder = write_bundle_files(base_files(), tmp_path / "bundle")
        archive = write_bundle_files(base_files(), tmp_path / "bundle.zip", zip=True)
    finally:
        os.umask(old)
    assert folder.stat().st_mode & 0o777 == 0o777 & ~umask
    assert (folder / "assets").stat().st_mode & 0o777 == 0o777 & ~umask
    assert (folder / "signals.json").stat().st_mode & 0o777 == 0o666 & ~umask
    assert archive.stat().st_mode & 0o777 == 0o666 & ~umask
