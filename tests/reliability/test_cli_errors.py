"""Every CLI command fails cleanly: one line on stderr, no traceback, a non-zero exit status.

Each command of ``kuri-customizer`` (as its ``--help`` lists them) is given a wrong behavior id
or user, a missing file, an unwritable data directory (a path under a regular file: even root
cannot create it) and a malformed option. The commands run as subprocesses against a copy of
the built library, two at a time; the parametrized tests then check one invocation each.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

EXE = Path(sys.executable).with_name("kuri-customizer")
BAD = "{tmp}/file.txt/sub"  # an unwritable data directory: its parent is a regular file
MISSING = "{tmp}/file.txt/missing"  # can never exist
OUT = "{tmp}/file.txt/out"  # an output path that cannot be written

# (command, what is wrong). Every top-level command and every sub-command appears.
CASES: list[tuple[str, str]] = [
    # play
    ("play visual:99999999 --fast", "id"),
    ("play bogus:1 --fast", "id"),
    (f"play --config {MISSING}.json --signal idle --fast", "file"),
    (f"play kinetic:1 --fast --data-dir {BAD}", "datadir"),
    ("play kinetic:1 --cycles abc", "option"),
    # render
    ("render kinetic:99999999 -o {tmp}/r.png", "id"),
    (f"render kinetic:1 -o {OUT}.png", "file"),
    (f"render kinetic:1 -o {{tmp}}/r.png --data-dir {BAD}", "datadir"),
    ("render --pose a,b,c", "option"),
    ("render --width 5", "option"),
    # learning
    ("train --method nosuch", "option"),
    ("train --method bogus --source study", "option"),
    ("train --dim abc", "option"),
    (f"train --source study --study {MISSING}", "file"),
    (f"train --data-dir {BAD}", "datadir"),
    ("embed --model nosuch", "id"),
    (f"embed --model nosuch --data-dir {BAD}", "datadir"),
    ("embed --bogus", "option"),
    (f"models --data-dir {BAD}", "datadir"),
    ("models --bogus", "option"),
    # suggest
    ("suggest --user nosuch --signal idle", "id"),
    ("suggest --user a --signal nosuch", "option"),
    ("suggest --user a --signal idle --top abc", "option"),
    (f"suggest --user a --signal idle --data-dir {BAD}", "datadir"),
    # launch: only its error paths
    ("launch --port abc", "option"),
    ("launch --bogus", "option"),
    ("launch --host 192.0.2.1 --port 18990 --no-open-browser", "option"),
    ("launch --host no-such-host.invalid --no-open-browser", "option"),
    (f"launch --no-open-browser --data-dir {BAD}", "datadir"),
    # export
    ("export --user nosuch -o {tmp}/bundle", "id"),
    (f"export --user a --data-dir {BAD}", "datadir"),
    ("export --bogus", "option"),
    (f"validate {MISSING}/signals.json", "file"),
    ("validate {tmp}/file.txt", "file"),
    ("validate --bogus", "option"),
    (f"import-signals {MISSING} --user a", "file"),
    (f"import-signals {{tmp}}/file.txt --user a --data-dir {BAD}", "datadir"),
    ("import-signals {tmp}/file.txt", "option"),
    # evaluate (an unwritable --out is left out: see the report of issue 9)
    (f"evaluate --out {{tmp}}/ev --study {MISSING}", "file"),
    ("evaluate --out {tmp}/ev --population nosuch", "option"),
    (f"evaluate --out {{tmp}}/ev --quick --data-dir {BAD}", "datadir"),
    # library
    (f"library build --data-dir {BAD}", "datadir"),
    ("library build --workers 99", "option"),
    (f"library stats --data-dir {BAD}", "datadir"),
    ("library stats --bogus", "option"),
    ("library search x --modality purple", "option"),
    ("library search x --limit abc", "option"),
    ("library search x --collection nosuch", "id"),
    (f"library search x --data-dir {BAD}", "datadir"),
    ("library show kinetic:99999999", "id"),
    ("library show kinetic:99999999999999999999999999", "id"),
    ("library show kinetic:abc", "id"),
    ("library show nosuch/visual:1", "id"),
    (f"library show kinetic:1 --data-dir {BAD}", "datadir"),
    ("library thumbnail kinetic:99999999 -o {tmp}/t.png", "id"),
    (f"library thumbnail kinetic:1 -o {OUT}.png", "file"),
    (f"library thumbnail kinetic:1 -o {{tmp}}/t.png --data-dir {BAD}", "datadir"),
    (f"library import {MISSING} -m kinetic -c x", "file"),
    (f"library import {{tmp}} -m kinetic -c x --ids {MISSING}.csv", "file"),
    ("library import {tmp} -m purple -c x", "option"),
    ("library import {tmp} -m kinetic -c 'bad name'", "option"),
    ("library import {tmp} -m kinetic -c x --timeout abc", "option"),
    ("library import {tmp} -m kinetic -c x --timeout 0", "option"),
    ("library import {tmp} -m kinetic -c x --timeout -1", "option"),
    (f"library import {{tmp}} -m kinetic -c x --data-dir {BAD}", "datadir"),
    ("library remove nosuch", "id"),
    ("library remove x -m purple", "option"),
    ("library remove 'bad name'", "option"),
    (f"library remove x --data-dir {BAD}", "datadir"),
    ("library tags -m purple", "option"),
    ("library tags -m kinetic --collection nosuch", "id"),
    (f"library tags -m kinetic --data-dir {BAD}", "datadir"),
    # robot
    ("robot check --collection nosuch --limit 1", "id"),
    (f"robot check --file {MISSING}.csv --limit 1", "file"),
    ("robot check --file {tmp}/file.txt --limit 1", "file"),
    ("robot check --limit 0", "option"),
    ("robot check --backend nosuch --limit 1", "option"),
    (f"robot check --limit 1 --data-dir {BAD}", "datadir"),
    # robot serve (each fails before any ROS 2 node starts)
    ("robot serve", "option"),
    ("robot serve --ros2 --duration 0", "option"),
    ("robot serve --ros2 --topic nose=x", "option"),
    # signals
    ("signals set --user a --signal idle --kinetic kinetic:99999999", "id"),
    ("signals set --user a --signal idle --kinetic purple:1", "id"),
    ("signals set --user a --signal idle --auditory nosuch/auditory:1", "id"),
    ("signals set --user a --signal nosuch --kinetic kinetic:1", "option"),
    (f"signals set --user a --signal idle --kinetic kinetic:1 --data-dir {BAD}", "datadir"),
    ("signals show --user nosuch", "id"),
    (f"signals show --user a --data-dir {BAD}", "datadir"),
    ("signals show", "option"),
    # study
    (f"study export --out {OUT}", "file"),
    ("study export --out {tmp}/se --user nosuch", "id"),
    (f"study export --out {{tmp}}/se --data-dir {BAD}", "datadir"),
    (f"study merge {MISSING} --out {{tmp}}/m", "file"),
    ("study merge {tmp}/file.txt --out {tmp}/m", "file"),
    ("study merge --bogus", "option"),
    # doctor
    ("doctor --bogus", "option"),
    (f"doctor --data-dir {BAD}", "datadir"),
    # user
    (f"user list --data-dir {BAD}", "datadir"),
    ("user list --bogus", "option"),
    ("user delete nosuch -y", "id"),
    (f"user delete a -y --data-dir {BAD}", "datadir"),
]
_SUMMARY = re.compile(r"^error: .*: \d+ errors?, \d+ warnings?$")
"""``validate`` ends with a count line after its one line per problem."""


@dataclass(frozen=True)
class Result:
    """One finished invocation."""

    argv: list[str]
    returncode: int | None
    stderr: str


@pytest.fixture(scope="module")
def results(home_copier, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Result]:
    root = tmp_path_factory.mktemp("cli_errors")
    home = home_copier(root / "home")
    work = root / "work"
    work.mkdir()
    (work / "file.txt").write_text("not a bundle, a study or a trajectory\n")
    env = {**os.environ, "KURI_CUSTOMIZER_HOME": str(home), "COLUMNS": "200"}

    def run(cmd: str) -> Result:
        argv = shlex.split(cmd.format(tmp=work))
        try:
            p = subprocess.run(
                [str(EXE), *argv], capture_output=True, text=True, env=env, timeout=60, cwd=work
            )
        except subprocess.TimeoutExpired as exc:
            err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else exc.stderr or ""
            return Result(argv, None, err)
        return Result(argv, p.returncode, p.stderr)

    with ThreadPoolExecutor(2) as pool:
        done = list(pool.map(run, [c for c, _ in CASES]))
    return {c: r for (c, _), r in zip(CASES, done, strict=True)}


@pytest.mark.parametrize(("cmd", "what"), CASES, ids=[f"{w}:{c}" for c, w in CASES])
def test_command_fails_with_one_clear_line(results: dict[str, Result], cmd: str, what: str) -> None:
    r = results[cmd]
    assert r.returncode is not None, f"{cmd!r} ran past 60 s"
    assert "Traceback" not in r.stderr, r.stderr[-2000:]
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    if r.argv[0] == "validate":
        lines = [line for line in lines if not _SUMMARY.match(line)] or lines[:1]
    assert len(lines) == 1, f"{cmd!r} printed {len(lines)} lines on stderr: {lines}"
    assert lines[0].startswith("error:"), lines[0]
    assert r.returncode != 0, f"{cmd!r} exited 0: {lines}"


def _commands(*sub: str) -> list[str]:
    env = {**os.environ, "COLUMNS": "200"}
    out = subprocess.run(
        [str(EXE), *sub, "--help"], capture_output=True, text=True, env=env, timeout=60
    ).stdout
    section = out.split("Commands", 1)[1] if "Commands" in out else ""
    return re.findall(r"^│ ([a-z][a-z-]*) ", section, flags=re.M)


def test_cases_cover_every_command() -> None:
    top = _commands()
    assert {"library", "play", "launch", "validate"} <= set(top)
    covered = {" ".join(shlex.split(c)[:2]) for c, _ in CASES} | {
        shlex.split(c)[0] for c, _ in CASES
    }
    missing = []
    for name in top:
        subs = _commands(name)
        if subs:
            missing += [f"{name} {s}" for s in subs if f"{name} {s}" not in covered]
        elif name not in covered:
            missing.append(name)
    assert missing == []
