"""Importing a user's own assets as a named collection.

    kuri-customizer library import ~/sounds --modality auditory --collection study \\
        --ids ../shared/clea-study/catalog/auditory_files.csv

Files are decoded in a child process (:mod:`kuri_customizer.library.decode`) into the data
directory's cache, so the originals may move. Ids come from an ids CSV (file → id) or number
the files 0.. in sorted path order. Tags come from a tags CSV (file → tags) or the words of the
file name. A broken file is reported by name and skipped; re-importing a collection updates it:
files that decode are (re)written, files that are gone are removed, and a file that fails
keeps its previous record. The records are written in one transaction (a crash before it
leaves the old collection); the collection is marked complete only once the import finished,
thumbnails included. Folders inside the data directory are refused (and the data directory's
files skipped when it lies inside the imported folder).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from kuri_customizer import paths
from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.library.build import insert_rows
from kuri_customizer.library.catalog import Library
from kuri_customizer.library.decode import EXTENSIONS, DecodeError, Decoder
from kuri_customizer.names import BehaviorRef, Modality, parse_modality, validate_collection_name

_FILE_COLUMNS = ("file", "fname", "filename", "path", "name")
_SPLIT_WORDS = re.compile(r"[^A-Za-z0-9]+|(?<=[a-z])(?=[A-Z])")


@dataclass
class ImportReport:
    """What an import did."""

    collection: str
    """The collection's name."""
    modality: Modality
    """The imported modality."""
    imported: list[BehaviorRef] = field(default_factory=list)
    """Behaviors written (new or updated), id order."""
    skipped: list[tuple[str, str]] = field(default_factory=list)
    """(file, reason) of every file that was not imported."""
    removed: list[BehaviorRef] = field(default_factory=list)
    """Behaviors of an earlier import whose file is gone."""
    ignored: int = 0
    """Files in the folder with other extensions."""

    def to_json(self) -> dict:
        """JSON-ready form."""
        return {
            "collection": self.collection,
            "modality": self.modality.value,
            "imported": [str(r) for r in self.imported],
            "skipped": [{"file": f, "reason": r} for f, r in self.skipped],
            "removed": [str(r) for r in self.removed],
            "ignored": self.ignored,
        }


def list_files(root: Path, modality: Modality) -> tuple[list[Path], int]:
    """Media files of ``modality`` under ``root`` (or ``root`` itself), sorted by relative path.

    Returns:
        (files, number of other files ignored). Hidden files and folders are skipped.
    """
    exts = EXTENSIONS[modality]
    if root.is_file():
        return [root], 0
    files, ignored = [], 0
    for p in root.rglob("*"):
        rel = p.relative_to(root)
        if any(part.startswith(".") for part in rel.parts) or not p.is_file():
            continue
        if p.suffix.lower() in exts:
            files.append(p)
        else:
            ignored += 1
    files.sort(key=lambda p: p.relative_to(root).as_posix())
    return files, ignored


def _read_rows(path: Path, what: str) -> list[list[str]]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValidationError(f"{path}: cannot read the {what} CSV ({exc})") from exc
    return [
        [c.strip() for c in r]
        for r in csv.reader(text.splitlines())
        if r and any(c.strip() for c in r)
    ]


def read_tags_csv(path: Path) -> dict[str, tuple[str, ...]]:
    """``file → tags`` from a CSV: first column the file, then tags separated by ';' or ','.

    A first row whose first cell is ``file``/``fname``/``filename``/``path``/``name`` is a header.
    """
    rows = _read_rows(path, "tags")
    if rows and rows[0][0].lower() in _FILE_COLUMNS:
        rows = rows[1:]
    out: dict[str, tuple[str, ...]] = {}
    for n, row in enumerate(rows, start=1):
        if len(row) < 2:
            raise ValidationError(f"{path}: row {n} {row!r}: expected FILE,TAGS")
        text = ";".join(row[1:]) if len(row) > 2 else row[1]
        sep = ";" if ";" in text else ","
        out[row[0]] = tuple(dict.fromkeys(t.strip().lower() for t in text.split(sep) if t.strip()))
    return out


def read_ids_csv(path: Path) -> dict[str, int]:
    """``file → id`` from a CSV with an id column and a file column (either order).

    Accepts the study's ``,fname`` layout (unnamed first column = id), a header naming ``id``
    and ``file``/``fname``/..., or no header (the all-integer column is the id).

    Raises:
        ValidationError: naming the file, row and problem (no id column, duplicate id...).
    """
    rows = _read_rows(path, "ids")
    if not rows:
        raise ValidationError(f"{path}: the ids CSV is empty")
    head = [c.lower() for c in rows[0]]
    id_col = file_col = None
    if not any(_is_int(c) for c in head) or any(c in _FILE_COLUMNS + ("id",) for c in head):
        body = rows[1:]
        id_col = next((i for i, c in enumerate(head) if c in ("id", "")), None)
        file_col = next((i for i, c in enumerate(head) if c in _FILE_COLUMNS), None)
    else:
        body = rows
    if id_col is None or file_col is None:
        width = max(len(r) for r in body) if body else 0
        ints = [i for i in range(width) if body and all(len(r) > i and _is_int(r[i]) for r in body)]
        others = [i for i in range(width) if i not in ints]
        if id_col is None and ints:
            id_col = ints[0]
        if file_col is None and others:
            file_col = others[0]
    if id_col is None or file_col is None:
        raise ValidationError(f"{path}: expected an integer id column and a file column")
    out: dict[str, int] = {}
    used: dict[int, str] = {}
    for n, row in enumerate(body, start=2 if body is not rows else 1):
        if len(row) <= max(id_col, file_col) or not _is_int(row[id_col]):
            raise ValidationError(
                f"{path}: row {n} {row!r}: expected an integer id and a file name"
            )
        ident, name = int(row[id_col]), row[file_col]
        if ident < 0:
            raise ValidationError(f"{path}: row {n}: id {ident} must be >= 0")
        if ident in used:
            raise ValidationError(f"{path}: row {n}: id {ident} already given to {used[ident]!r}")
        used[ident] = name
        out[name] = ident
    return out


def _is_int(text: str) -> bool:
    return bool(re.fullmatch(r"-?\d+", text.strip()))


def _lookup(table: dict, rel: str, name: str, stem: str) -> object | None:
    for key in (rel, name, stem):
        if key in table:
            return table[key]
    return None


def name_words(path: Path) -> tuple[str, ...]:
    """Lower-case words of a file name (``blueLight-02.gif`` → ``blue``, ``light``)."""
    words = [w.lower() for w in _SPLIT_WORDS.split(path.stem) if w and not w.isdigit()]
    return tuple(dict.fromkeys(w for w in words if len(w) > 1))


def check_import_source(path: Path | str, data_dir: Path, *, timeout_s: float = 30.0) -> None:
    """Refuse what an import cannot do: a missing path, a folder inside the data directory
    (its caches, models and exports would be imported into itself) or a timeout that is not
    a positive number of seconds.

    Raises:
        NotFoundError: ``path`` does not exist. ValidationError: the other cases.
    """
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
        raise ValidationError(f"--timeout: {timeout_s!r} seconds per file; expected a number > 0")
    root = Path(path).expanduser()
    if not root.exists():
        raise NotFoundError(f"{root}: no such file or folder to import")
    home = Path(data_dir).resolve()
    if root.resolve() == home or home in root.resolve().parents:
        raise ValidationError(
            f"{root}: is inside the data directory {home} (its caches, models and exports); "
            "import media from a folder of your own"
        )


def import_collection(
    lib: Library,
    path: Path | str,
    *,
    modality: Modality | str,
    collection: str,
    tags_csv: Path | str | None = None,
    ids_csv: Path | str | None = None,
    timeout_s: float = 30.0,
    in_process: bool = False,
    on_file: Callable[[str, str | None], None] | None = None,
) -> ImportReport:
    """Import the files of ``modality`` under ``path`` into ``collection``.

    Args:
        lib: the library to import into.
        path: a folder (searched recursively) or one file.
        modality: what the files are.
        collection: the collection's name (letters, digits, ``_.-``).
        tags_csv: CSV file → tags; files it does not list get their name's words.
        ids_csv: CSV file → id; files it does not list are skipped.
        timeout_s: seconds one file may take to decode.
        in_process: decode in this process instead of a child (trusted files).
        on_file: called as ``on_file(relative_path, error_or_None)`` after each file.

    Raises:
        NotFoundError: ``path`` does not exist.
        ValidationError: bad collection name or malformed CSV.
    """
    m = parse_modality(modality)
    validate_collection_name(collection)
    root = Path(path).expanduser()
    check_import_source(root, Path(lib.data_dir), timeout_s=timeout_s)
    home = Path(lib.data_dir).resolve()
    tags_map = read_tags_csv(Path(tags_csv)) if tags_csv else {}
    ids_map = read_ids_csv(Path(ids_csv)) if ids_csv else None
    files, ignored = list_files(root, m)
    if home in root.resolve().parents or root.resolve() in home.parents:  # data dir inside
        inside = [f for f in files if home == f.resolve() or home in f.resolve().parents]
        files = [f for f in files if f not in set(inside)]
        ignored += len(inside)
    report = ImportReport(collection, m, ignored=ignored)
    base = root if root.is_dir() else root.parent

    planned: list[tuple[int, Path, str]] = []
    for i, f in enumerate(files):
        rel = f.relative_to(base).as_posix()
        if ids_map is None:
            planned.append((i, f, rel))
            continue
        ident = _lookup(ids_map, rel, f.name, f.stem)
        if ident is None:
            report.skipped.append((rel, f"no id for it in {Path(str(ids_csv)).name}"))
        else:
            planned.append((int(ident), f, rel))  # type: ignore[call-overload]

    cache = paths.cache_dir(lib.data_dir) / "imported" / collection / m.value
    rows, tag_rows, written = [], [], []
    decoder = Decoder(timeout_s=timeout_s, in_process=in_process)
    try:
        for ident, f, rel in planned:
            try:
                sha = hashlib.sha256(f.read_bytes()).hexdigest()[:16]
                dest = cache / f"{ident}-{sha}.npz"
                decoded = decoder.decode(f, m, dest)
            except (OSError, DecodeError) as exc:
                reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
                report.skipped.append((rel, reason))
                if on_file:
                    on_file(rel, reason)
                continue
            found = _lookup(tags_map, rel, f.name, f.stem)
            tags: tuple[str, ...] = (
                tuple(found) if isinstance(found, tuple) and found else name_words(f)
            )
            recipe = {
                "file": Path(decoded.cache_file).relative_to(lib.data_dir).as_posix(),
                "sha": sha,
                "original": str(f.resolve()),
            }
            rows.append(
                (
                    collection,
                    1,
                    m.value,
                    ident,
                    f.stem,
                    json.dumps(list(tags)),
                    f"Imported {m.value} {rel} ({decoded.summary}).",
                    str(f.resolve()),
                    json.dumps(recipe, sort_keys=True),
                    decoded.duration_s,
                )
            )
            tag_rows.append(list(tags))
            written.append(ident)
            if on_file:
                on_file(rel, None)
    finally:
        decoder.close()

    _commit(
        lib,
        report,
        rows,
        tag_rows,
        planned_ids={i for i, _, _ in planned},
        origin=str(root.resolve()),
    )
    report.imported = [BehaviorRef(collection, m, i) for i in sorted(written)]
    _clean_cache(lib, collection, m, cache)
    for ref in report.imported:
        try:
            lib.thumbnail(ref)
        except Exception as exc:  # noqa: BLE001 - a thumbnail must not undo an import
            report.skipped.append((str(ref), f"imported, but its thumbnail failed ({exc})"))
    with lib.transaction() as conn:  # the import finished: only now is the collection complete
        conn.execute(
            "UPDATE lib_sources SET complete=1 WHERE collection=? AND modality=?",
            (collection, m.value),
        )
    return report


def _commit(
    lib: Library,
    report: ImportReport,
    rows: list[tuple],
    tag_rows: list[list[str]],
    *,
    planned_ids: set[int],
    origin: str,
) -> None:
    """Write the import in one transaction and update the collection's version."""
    c, m = report.collection, report.modality
    new_ids = {r[3] for r in rows}
    with lib.transaction() as conn:
        old = {
            int(i)
            for (i,) in conn.execute(
                "SELECT id FROM lib_behaviors WHERE collection=? AND modality=?", (c, m.value)
            )
        }
        # Files that are gone are removed; files that failed this time keep their old record.
        gone = sorted(old - planned_ids)
        replace = sorted(new_ids | set(gone))
        conn.executemany(
            "DELETE FROM lib_behaviors WHERE collection=? AND modality=? AND id=?",
            [(c, m.value, i) for i in replace],
        )
        insert_rows(conn, rows, tag_rows, m.value)
        digest = hashlib.sha256()
        for ident, recipe in conn.execute(
            "SELECT id, recipe FROM lib_behaviors WHERE collection=? AND modality=? ORDER BY id",
            (c, m.value),
        ):
            digest.update(f"{ident}:{json.loads(recipe).get('sha')};".encode())
        count = conn.execute(
            "SELECT COUNT(*) FROM lib_behaviors WHERE collection=? AND modality=?", (c, m.value)
        ).fetchone()[0]
        if count:
            conn.execute(
                "INSERT OR REPLACE INTO lib_sources "
                "(collection, modality, version, complete, thumbs_complete, count, origin, updated) "
                "VALUES (?, ?, ?, 0, 0, ?, ?, ?)",
                (c, m.value, digest.hexdigest()[:16], count, origin, time.time()),
            )
        else:
            conn.execute("DELETE FROM lib_sources WHERE collection=? AND modality=?", (c, m.value))
    report.removed = [BehaviorRef(c, m, i) for i in gone]


def _clean_cache(lib: Library, collection: str, m: Modality, cache: Path) -> None:
    """Delete cached files no record points at any more."""
    if not cache.is_dir():
        return
    keep = {
        json.loads(r)["file"].rsplit("/", 1)[-1]
        for (r,) in lib.execute(
            "SELECT recipe FROM lib_behaviors WHERE collection=? AND modality=?",
            (collection, m.value),
        )
    }
    for f in cache.iterdir():
        if f.is_file() and f.name not in keep and not f.name.startswith("."):
            f.unlink(missing_ok=True)
    thumbs = paths.cache_dir(lib.data_dir) / "thumbnails" / collection / m.value
    if thumbs.is_dir():
        current = {Path(k).stem for k in keep}  # "<id>-<sha>"
        for f in thumbs.iterdir():
            if f.is_file() and f.stem not in current:
                f.unlink(missing_ok=True)


def remove_collection(
    lib: Library, collection: str, *, modality: Modality | str | None = None
) -> int:
    """Delete an imported collection (or one modality of it) and its cached data; returns count."""
    validate_collection_name(collection)
    mods = [parse_modality(modality).value] if modality else [m.value for m in Modality]
    with lib.transaction() as conn:
        n = 0
        for mv in mods:
            n += conn.execute(
                "DELETE FROM lib_behaviors WHERE collection=? AND modality=?", (collection, mv)
            ).rowcount
            conn.execute(
                "DELETE FROM lib_sources WHERE collection=? AND modality=?", (collection, mv)
            )
    for mv in mods:
        shutil.rmtree(
            paths.cache_dir(lib.data_dir) / "imported" / collection / mv, ignore_errors=True
        )
        shutil.rmtree(
            paths.cache_dir(lib.data_dir) / "thumbnails" / collection / mv, ignore_errors=True
        )
    return n
