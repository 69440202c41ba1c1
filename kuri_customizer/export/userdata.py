"""The user's data in and out: import a bundle's choices, CSV export, merging participants'
data directories, and deleting a user's files.

    study_export(data_dir, Path("out"))                 # CSVs documented in docs/data-schema.md
    study_merge([Path("p1"), Path("p2")], Path("all"))  # users renamed on conflict
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import re
import shutil
import time
from pathlib import Path
from typing import Any

from kuri_customizer import paths
from kuri_customizer.errors import KuriError
from kuri_customizer.export.bundle import BundleReader
from kuri_customizer.export.schema import read_signals_json
from kuri_customizer.names import MODALITIES, SIGNALS, BehaviorRef, Modality, Signal
from kuri_customizer.store import Store
from kuri_customizer.store.merge import copy_user, open_source


def safe_file_part(name: str) -> str:
    """``name`` with every character outside ``A-Za-z0-9_+-`` replaced by ``_`` (for files)."""
    return re.sub(r"[^A-Za-z0-9_+-]", "_", str(name)) or "_"


def default_export_path(data_dir: Path, user: str, *, zip: bool) -> Path:
    """``exports/kuri-signals-<key>-<stamp>[.zip]`` in the data directory, ``<key>`` being
    :func:`paths.user_file_key` of the user (injective: no two users share a name)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    name = f"kuri-signals-{paths.user_file_key(user)}-{stamp}" + (".zip" if zip else "")
    return Path(data_dir) / "exports" / name


def import_signals(data_dir: Path, path: Path, user: str) -> dict[Signal, dict[Modality, Any]]:
    """Make a bundle's choices ``user``'s current finalization (one transaction).

    Returns the imported choices (every signal and modality; None = left out).

    Raises:
        NotFoundError: no bundle at ``path``. ValidationError: its signals.json is malformed.
    """
    with BundleReader(Path(path)) as reader:
        doc = read_signals_json(reader.read(reader.json_name), where=reader.json_name)
    choices: dict[Signal, dict[Modality, Any]] = {}
    for signal in SIGNALS:
        per = doc["signals"][signal.value]
        choices[signal] = {
            m: None if per[m.value] is None else BehaviorRef.parse(per[m.value]["ref"])
            for m in MODALITIES
        }
    with Store.open(data_dir) as store:
        store.finalize_many(user, choices)
    return choices


def user_files(data_dir: Path, user: str) -> list[Path]:
    """Files and folders in the data directory that belong to ``user``: those the store records
    as theirs (exports into the data directory, see ``Store.record_file``), their personal models
    (``models/**/user-<key>.*``) and the embeddings cached with them
    (``cache/learning/emb-user-<key>.*``), ``<key>`` being :func:`paths.user_file_key` of the
    name. Files are never matched by a prefix of another spelling of the name."""
    root = Path(data_dir)
    with Store.open(root) as store:
        recorded = store.user_file_paths(user)
    out: list[Path] = [
        root / rel for rel in recorded if (root / rel).exists() or (root / rel).is_symlink()
    ]
    prefix = f"user-{paths.user_file_key(user)}."
    models = root / "models"
    if models.is_dir():
        out += sorted(p for p in models.rglob("*") if p.name.startswith(prefix))
    learning_cache = root / "cache" / "learning"
    if learning_cache.is_dir():  # embeddings computed with the user's personal models
        out += sorted(
            p
            for p in learning_cache.iterdir()
            if p.name.startswith(f"emb-{prefix}") and p.is_file()
        )
    seen: set[Path] = set()
    unique = []
    for p in out:
        if p not in seen and not any(q in seen for q in p.parents):
            seen.add(p)
            unique.append(p)
    return unique


def delete_user(data_dir: Path, user: str) -> tuple[dict[str, int], list[Path]]:
    """Delete every row and file of ``user``; returns (rows per table, files removed).

    Raises:
        NotFoundError: no such user.
    """
    root = Path(data_dir)
    with Store.open(root) as store:
        name = store.user(user, create=False).name
    files = user_files(root, name)
    with Store.open(root) as store:
        rows = store.delete_user(name)
    removed = []
    for p in files:
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise KuriError(f"{p}: cannot delete it ({exc.strerror})") from exc
    return rows, removed


# -- CSV export ------------------------------------------------------------------------------


def _iso(t: float) -> str:
    return _dt.datetime.fromtimestamp(t, _dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _refs(refs: Any) -> str:
    return ";".join(str(r) for r in refs)


def _csv(rows: list[list[Any]], header: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def study_export(data_dir: Path, out_dir: Path, *, user: str | None = None) -> dict[str, int]:
    """Write the logged data (all users, or one) as CSVs into ``out_dir``; rows per file.

    Each file is written atomically; times are ISO 8601 UTC. The columns are documented in
    docs/data-schema.md.

    Raises:
        NotFoundError: ``user`` given and unknown. KuriError: ``out_dir`` not writable.
    """
    with Store.open(data_dir) as store:
        users = [store.user(user, create=False)] if user else store.list_users()
        names = {u.name for u in users}
        only = user if user else None
        sets = store.presented_sets(user=only)
        answers = store.query_answers(user=only)
        ranks = store.rankings(user=only)
        searches = [e for e in store.events(user=only) if e.kind == "search"]
        finals = {u.name: store.final_signals(u.name) for u in users}
        final_times: dict[tuple[str, str], float] = {}
        for f in store.finalizations(user=only):
            final_times[(f.user, f.signal.value)] = f.time
    tables: dict[str, str] = {}
    tables["users.csv"] = _csv(
        [[u.name, _iso(u.created)] for u in users if u.name in names], ["user", "created"]
    )
    tables["presented_sets.csv"] = _csv(
        [
            [s.id, s.user, s.signal.value, s.modality.value, s.context, _iso(s.time)]
            + [_refs(s.explored), _refs(s.ignored), _refs(s.shown)]
            for s in sets
        ],
        ["set_id", "user", "signal", "modality", "context", "time", "explored", "ignored", "shown"],
    )
    tries = [
        [n, s.id, s.user, s.signal.value, s.modality.value, str(ref), _iso(t)]
        for s in sets
        for n, (ref, t) in enumerate(s.tries)
    ]
    tables["tries.csv"] = _csv(
        tries, ["try_index", "set_id", "user", "signal", "modality", "ref", "time"]
    )
    tables["queries.csv"] = _csv(
        [
            [a.id, a.user, a.signal.value, a.modality.value, _iso(a.time), _refs(a.options)]
            + ["" if a.choice is None else str(a.choice)]
            for a in answers
        ],
        ["answer_id", "user", "signal", "modality", "time", "options", "choice"],
    )
    tables["rankings.csv"] = _csv(
        [
            [r.id, r.user, r.signal.value, r.modality.value, "" if r.trial is None else r.trial]
            + [i, i, str(ref), r.conditions[i] or "", _iso(r.time)]
            for r in ranks
            for i, ref in enumerate(r.worst_to_best)
        ],
        ["ranking_id", "user", "signal", "modality", "trial", "position", "rank", "ref"]
        + ["condition", "time"],
    )
    final_rows = []
    for name, per_signal in finals.items():
        for signal, per in per_signal.items():
            cells = []
            for m in MODALITIES:
                ref = per.get(m, "")
                cells.append("none" if ref is None else str(ref))
            t = final_times.get((name, signal.value))
            final_rows.append([name, signal.value, *cells, "" if t is None else _iso(t)])
    tables["final_signals.csv"] = _csv(
        final_rows, ["user", "signal", "visual", "auditory", "kinetic", "time"]
    )
    tables["searches.csv"] = _csv(
        [
            [
                e.id,
                e.user,
                e.signal.value if e.signal else "",
                e.modality.value if e.modality else "",
            ]
            + [e.data["query"], ";".join(e.data["tags"]), _iso(e.time)]
            for e in searches
        ],
        ["search_id", "user", "signal", "modality", "query", "tags", "time"],
    )
    out = Path(out_dir)
    try:
        for name, text in tables.items():
            paths.atomic_write_text(out / name, text)
    except OSError as exc:
        raise KuriError(f"{out}: cannot write the CSVs ({exc.strerror})") from exc
    return {name: text.count("\n") - 1 for name, text in tables.items()}


def study_merge(sources: list[Path], out_dir: Path) -> list[dict[str, Any]]:
    """Combine several data directories' users and events into ``out_dir``'s store.

    A user whose name is already taken in the target (by an earlier source or the target
    itself) is renamed ``<name>-<source folder name>`` (then ``-2``, ``-3``...). The library
    tables are not copied (each data directory rebuilds its own). Sources are only read.

    Returns:
        One dict per copied user: ``source``, ``user``, ``as`` (the name in the target),
        ``renamed`` and ``rows`` (per table).

    Raises:
        NotFoundError / KuriError: a source that is not a data directory, or unreadable.
    """

    if not sources:
        raise KuriError("study merge: give at least one data directory to merge")
    out = Path(out_dir)
    resolved = {Path(s).resolve() for s in sources}
    if out.resolve() in resolved:
        raise KuriError(f"{out}: the target cannot also be a source")
    report = []
    with Store.open(out) as target:
        for src_dir in sources:
            with open_source(Path(src_dir)) as conn:
                names = [r[0] for r in conn.execute("SELECT name FROM users ORDER BY id")]
                for name in names:
                    taken = {u.name for u in target.list_users()}
                    new = name
                    if new in taken:
                        base = f"{name}-{safe_file_part(Path(src_dir).resolve().name)}"[:64]
                        new, k = base, 2
                        while new in taken:
                            new = f"{base[:60]}-{k}"
                            k += 1
                    rows = copy_user(conn, target, name, new)
                    report.append(
                        {
                            "source": str(src_dir),
                            "user": name,
                            "as": new,
                            "renamed": new != name,
                            "rows": rows,
                        }
                    )
    return report
