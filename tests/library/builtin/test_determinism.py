"""Built-in visual and auditory entries are the same on every machine and interpreter run."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

from kuri_customizer.library.builtin.auditory import AuditorySource
from kuri_customizer.library.builtin.visual import VisualSource

SCRIPT = """
import hashlib, json, sys
from kuri_customizer.library.builtin.auditory import AuditorySource
from kuri_customizer.library.builtin.visual import VisualSource
for src in (VisualSource(), AuditorySource()):
    rows = [[e.id, e.name, list(e.tags), e.description, e.recipe, e.duration_s] for e in src.entries()]
    print(hashlib.sha256(json.dumps(rows, sort_keys=True).encode()).hexdigest())
"""


GOLDEN = {
    "visual-2": "8adc591b6d45f9476ddb151b67d868f12d29e1354c07d6271df0ab7f3e1ab8a5",
    "auditory-1": "e889d2ff08c9ea130411d066e1e1fcbe59fb909b3b81c63e7160534004c8846d",
}
"""sha256 of every entry, per source version. A change here changes every install's library:
bump the source's ``version`` and record the new digest."""


def _digest(src: VisualSource | AuditorySource) -> str:
    rows = [
        [e.id, e.name, list(e.tags), e.description, e.recipe, e.duration_s] for e in src.entries()
    ]
    return hashlib.sha256(json.dumps(rows, sort_keys=True).encode()).hexdigest()


def test_entries_do_not_depend_on_the_hash_seed() -> None:
    here = [_digest(VisualSource()), _digest(AuditorySource())]
    for seed in ("12345",):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run(
            [sys.executable, "-c", SCRIPT],
            env=env,
            capture_output=True,
            text=True,
            check=True,
            timeout=120,
        )
        assert out.stdout.split() == here


def test_entries_match_the_recorded_digest() -> None:
    for src in (VisualSource(), AuditorySource()):
        assert src.version in GOLDEN, f"record the digest of {src.version}"
        assert _digest(src) == GOLDEN[src.version], (
            f"{src.version}: entries changed; bump the version"
        )
