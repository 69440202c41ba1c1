"""Benchmark: hostile bundles (issue 15) — peak memory and time of each command on each case.

    .venv/bin/python benchmarks/bench_tampered.py            # the red-team sizes (1 GB members)
    .venv/bin/python benchmarks/bench_tampered.py --small    # the test suite's sizes

Builds :func:`kuri_customizer.export.tampered.make_corpus` in a temp folder (``full=True``: a
1 GB WAV member, a 1 GB signals.json, a GIF of 10,000 frames of 256 x 256, a 12000 x 12000
PNG, a frame list naming one PNG 20,000 times, a FIFO, a symlink loop ...), then runs
``validate``, ``play --config … --signal idle --fast`` and ``import-signals`` on every case
under ``/usr/bin/time -v``. Each row: exit status, peak RSS (MiB), wall and CPU seconds, and
the first error line. The issue's limit: peak ≤ 300 MB per command, one ``error:`` line,
non-zero exit. ``import-signals`` reads only signals.json, so asset cases pass it (exit 0).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXE = Path(sys.executable).with_name("kuri-customizer")
LIMIT_MB = 300.0
_SUMMARY = re.compile(r"^error: .*: \d+ errors?, \d+ warnings?$")
"""``validate``'s count line after its one line per problem."""
PLAY_IGNORES = {"gif-over-300-frames"}
"""Cases ``play`` rightly plays: it reads the PNG frames, never the GIF."""
COMMANDS = {
    "validate": lambda p: ["validate", str(p)],
    "play": lambda p: ["play", "--config", str(p), "--signal", "idle", "--fast"],
    "import-signals": lambda p: ["import-signals", str(p), "--user", "red-team"],
}


def timed(argv: list[str], env: dict[str, str], timeout: float) -> dict[str, object]:
    """Run ``argv`` under /usr/bin/time -v; peak RSS, wall and CPU time, exit, stderr."""
    t0 = time.perf_counter()
    try:
        p = subprocess.run(
            ["/usr/bin/time", "-v", str(EXE), *argv],
            capture_output=True,
            text=True,
            env=env,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return {"rc": None, "rss": float("nan"), "wall": timeout, "cpu": float("nan"), "err": ""}
    wall = time.perf_counter() - t0
    text = p.stderr

    def field(name: str) -> float:
        m = re.search(rf"{re.escape(name)}: ([0-9.:]+)", text)
        return float(m.group(1)) if m else float("nan")

    lines = [
        ln
        for ln in text.splitlines()
        if ln.strip()
        and not ln.startswith("\t")
        and "Command exited" not in ln
        and not _SUMMARY.match(ln)
    ]
    err = next((ln for ln in lines if ln.startswith("error:")), lines[0] if lines else "")
    return {
        "rc": p.returncode,
        "rss": field("Maximum resident set size (kbytes)") / 1024.0,
        "wall": wall,
        "cpu": field("User time (seconds)") + field("System time (seconds)"),
        "err": err,
        "lines": sum(ln.startswith("error:") for ln in lines),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="the test suite's sizes")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds per command")
    args = parser.parse_args(argv)
    if not Path("/usr/bin/time").exists():
        raise SystemExit("needs /usr/bin/time (GNU time: apt-get install time)")
    from kuri_customizer.export.tampered import make_corpus, remove_corpus

    tmp = Path(tempfile.mkdtemp(prefix="kuri-tampered-"))
    env = {
        **os.environ,
        "KURI_CUSTOMIZER_HOME": str(tmp / "home"),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        "OMP_NUM_THREADS": "1",
    }
    worst = 0.0
    bad = 0
    try:
        t0 = time.perf_counter()
        cases = make_corpus(tmp / "corpus", full=not args.small)
        print(f"corpus: {len(cases)} cases written in {time.perf_counter() - t0:.1f} s")
        print(f"load: {Path('/proc/loadavg').read_text().strip()}")
        print(f"{'case':<32} {'command':<15} {'exit':>4} {'peak MiB':>9} {'wall s':>7} "
              f"{'CPU s':>6}  first error line")  # fmt: skip
        for case in cases:
            size = sum(f.stat().st_size for f in case.path.rglob("*") if f.is_file()) if (
                case.path.is_dir()
            ) else case.path.stat().st_size  # fmt: skip
            for name, make in COMMANDS.items():
                r = timed(make(case.path), env, args.timeout)
                rss = float(r["rss"])  # type: ignore[arg-type]
                worst = max(worst, rss if rss == rss else 0.0)
                refused = r["rc"] not in (0, None)
                must_refuse = name == "validate" or (
                    name == "play" and case.name not in PLAY_IGNORES
                )
                if must_refuse and (not refused or r.get("lines") != 1):
                    bad += 1
                if rss > LIMIT_MB * 1e6 / 2**20 or r["rc"] is None:
                    bad += 1
                rc = "T/O" if r["rc"] is None else r["rc"]
                print(
                    f"{case.name:<32} {name:<15} {rc:>4} {rss:9.0f} {float(r['wall']):7.2f} "  # type: ignore[arg-type]
                    f"{float(r['cpu']):6.2f}  {str(r['err'])[:110]}"  # type: ignore[arg-type]
                )
            print(f"{'':<32} ({size / 2**20:.1f} MiB on disk)")
    finally:
        remove_corpus(tmp / "corpus")
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"worst peak: {worst:.0f} MiB (limit {LIMIT_MB:.0f} MB = {LIMIT_MB * 1e6 / 2**20:.0f} MiB);"
          f" failures: {bad}")  # fmt: skip
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
