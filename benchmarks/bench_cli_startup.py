"""``kuri-customizer --help`` start-up: wall and CPU time of a fresh process, per source tree.

    .venv/bin/python benchmarks/bench_cli_startup.py [--runs 15] [TREE ...]

Each TREE is a checkout of the repository (default: this one), e.g. an older commit's
``git archive <commit> | tar -x -C /tmp/old``; the runs alternate between the trees so they
share the machine's load. Prints median and p95 wall and CPU (user + system
of the child) in ms, each tree's median ratio to the first, and the load average.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def one_run(tree: Path) -> tuple[float, float]:
    """(wall s, CPU s) of ``python -m kuri_customizer --help`` importing from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "kuri_customizer", "--help"],
        env=env, cwd=tree, check=True, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="*", type=Path, default=[REPO])
    ap.add_argument("--runs", type=int, default=15)
    args = ap.parse_args()
    trees = [t.resolve() for t in args.trees]
    load_before = Path("/proc/loadavg").read_text().strip()
    for tree in trees:  # warm the file cache and .pyc files
        one_run(tree)
    walls: dict[Path, list[float]] = {t: [] for t in trees}
    cpus: dict[Path, list[float]] = {t: [] for t in trees}
    for _ in range(args.runs):
        for tree in trees:
            wall, cpu = one_run(tree)
            walls[tree].append(wall)
            cpus[tree].append(cpu)
    load_after = Path("/proc/loadavg").read_text().strip()
    print(f"# kuri-customizer --help, {args.runs} runs per tree, alternating")
    print(f"load before: {load_before}   after: {load_after}   cores: {os.cpu_count()}")
    print(
        f"{'tree':<28} {'wall p50':>9} {'wall p95':>9} {'cpu p50':>8} {'cpu p95':>8} {'x first':>8}"
    )
    base = float(np.median(walls[trees[0]]))
    for tree in trees:
        w, c = np.array(walls[tree]) * 1000, np.array(cpus[tree]) * 1000
        print(
            f"{str(tree)[-28:]:<28} {np.median(w):>9.0f} {np.percentile(w, 95):>9.0f} "
            f"{np.median(c):>8.0f} {np.percentile(c, 95):>8.0f} {np.median(w) / 1000 / base:>8.2f}"
        )


if __name__ == "__main__":
    main()
