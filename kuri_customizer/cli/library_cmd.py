"""``kuri-customizer library ...``: build, browse and extend the behavior library.

kuri-customizer library build
kuri-customizer library stats --json
kuri-customizer library search "look left" --modality kinetic --tag blink --limit 5
kuri-customizer library show kinetic:5 --data --json
kuri-customizer library thumbnail visual:10 -o icon.png
kuri-customizer library import ~/sounds --modality auditory --collection mine --tags tags.csv
kuri-customizer library tags --modality kinetic --json
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from kuri_customizer.cli.common import DataDirOpt, JsonOpt, print_json, resolve_data_dir
from kuri_customizer.errors import KuriError, NotFoundError
from kuri_customizer.names import BehaviorRef, parse_modality

if TYPE_CHECKING:
    from kuri_customizer.library.catalog import Library

lib_app = typer.Typer(help="Build, search and extend the behavior library.", no_args_is_help=True)

ModalityOpt = Annotated[
    str | None, typer.Option("--modality", "-m", help="visual, auditory or kinetic.")
]
CollectionFilterOpt = Annotated[
    str | None, typer.Option("--collection", help="Only this collection.")
]


def register(app: typer.Typer) -> None:
    """Add the ``library`` sub-app to ``app``."""
    app.add_typer(lib_app, name="library")


def _open(data_dir: Path | None, *, progress: bool = True) -> Any:
    from kuri_customizer.library import open_library

    return open_library(resolve_data_dir(data_dir), build=True, progress=progress)


def _record(b: Any) -> dict[str, Any]:
    return {
        "ref": str(b.ref),
        "collection": b.ref.collection,
        "modality": b.modality.value,
        "id": b.ref.id,
        "name": b.label,
        **({"study_name": b.study_name} if b.study_name else {}),
        "tags": list(b.tags),
        "description": b.description,
        "source": b.source,
        "duration_s": b.duration_s,
    }


@lib_app.command("build")
def build_cmd(
    data_dir: DataDirOpt = None,
    force: Annotated[bool, typer.Option("--force", help="Rebuild even when up to date.")] = False,
    workers: Annotated[
        int, typer.Option("--workers", min=1, max=16, help="Thumbnail processes.")
    ] = 2,
    json_out: JsonOpt = False,
) -> None:
    """Build (or update) the builtin library: records and thumbnails."""
    from kuri_customizer.library import Library
    from kuri_customizer.library.build import build_builtin

    with Library(resolve_data_dir(data_dir)) as lib:
        report = build_builtin(lib, progress=not json_out, workers=workers, force=force)
        stats = lib.stats()
    if json_out:
        print_json({"built": report, **stats})
    else:
        for m, did in report.items():
            what = "rebuilt" if "records" in did else "up to date"
            typer.echo(
                f"{m}: {stats['modalities'].get(m, 0)} behaviors, {what} ({did['seconds']:.1f} s)"
            )


@lib_app.command("stats")
def stats_cmd(data_dir: DataDirOpt = None, json_out: JsonOpt = False) -> None:
    """Counts per modality and per source."""
    with _open(data_dir, progress=not json_out) as lib:
        stats = lib.stats()
        stats["collections"] = lib.collections()
    if json_out:
        print_json(stats)
        return
    for m, n in stats["modalities"].items():
        typer.echo(f"{m:9s} {n:6d}")
    for c, per in stats["sources"].items():
        typer.echo(f"  {c}: " + ", ".join(f"{m} {n}" for m, n in per.items()))
    typer.echo(f"version {stats['version']}")


def _check_collection(lib: Library, collection: str | None) -> None:
    """An unknown ``--collection`` is an error, not an empty result."""
    if collection is None:
        return
    known = sorted({c["collection"] for c in lib.collections()})
    if collection not in known:
        raise NotFoundError(
            f"--collection {collection!r}: no such collection; known: {', '.join(known)}"
        )


@lib_app.command("search")
def search_cmd(
    query: Annotated[str, typer.Argument(help="Words to search for ('' lists).")] = "",
    modality: ModalityOpt = None,
    tag: Annotated[
        list[str] | None, typer.Option("--tag", "-t", help="Required tag (repeatable).")
    ] = None,
    limit: Annotated[int, typer.Option("--limit", "-n", help="At most this many (1-100).")] = 20,
    collection: CollectionFilterOpt = None,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Ranked full-text search over names, tags and descriptions."""
    with _open(data_dir, progress=not json_out) as lib:
        _check_collection(lib, collection)
        hits = lib.search(
            query,
            modality=parse_modality(modality) if modality else None,
            tags=tuple(tag or ()),
            collection=collection,
            limit=limit,
        )
    if json_out:
        print_json([_record(b) for b in hits])
        return
    if not hits:
        typer.echo("no behaviors match", err=True)
    for b in hits:
        typer.echo(f"{str(b.ref):24s} {b.label}  [{', '.join(b.tags[:8])}]")


@lib_app.command("show")
def show_cmd(
    ref: Annotated[str, typer.Argument(help="MODALITY:ID or COLLECTION/MODALITY:ID.")],
    data: Annotated[
        bool, typer.Option("--data", help="Include the data (kinetic rows) or its shape.")
    ] = False,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """One behavior's record (and with --data, its data)."""
    r = BehaviorRef.parse(ref)
    with _open(data_dir, progress=not json_out) as lib:
        b = lib.get(r)
        out = _record(b)
        out["recipe"] = b.recipe
        if data:
            out["data"] = data_summary(lib.load(r), full=True)
    if json_out:
        print_json(out)
        return
    for key in ("ref", "name", "study_name", "description", "source", "duration_s"):
        if key in out:
            typer.echo(f"{key:12s} {out[key]}")
    typer.echo(f"{'tags':12s} {', '.join(out['tags'])}")
    if data:
        summary = {k: v for k, v in out["data"].items() if k != "trajectory"}
        typer.echo(f"{'data':12s} {summary}")
        for row in out["data"].get("trajectory", []):
            typer.echo(" ".join(f"{v:6.2f}" for v in row))


def data_summary(d: Any, *, full: bool) -> dict[str, Any]:
    """JSON-ready summary of behavior data (kinetic: rows when ``full``; others: shapes)."""
    from kuri_customizer.library.records import AuditoryData, KineticData, VisualData

    if isinstance(d, KineticData):
        out: dict[str, Any] = {
            "kind": "kinetic",
            "columns": ["pan", "tilt", "eyelids"],
            "shape": list(d.trajectory.shape),
            "rate": d.rate,
            "duration_s": d.duration_s,
        }
        if full:
            out["trajectory"] = [[round(float(v), 6) for v in row] for row in d.trajectory]
            if d.times is not None:
                out["times"] = [round(float(t), 6) for t in d.times]
        return out
    if isinstance(d, VisualData):
        return {
            "kind": "visual",
            "shape": list(d.frames.shape),
            "dtype": str(d.frames.dtype),
            "fps": d.fps,
            "duration_s": d.duration_s,
        }
    if isinstance(d, AuditoryData):
        return {
            "kind": "auditory",
            "shape": list(d.waveform.shape),
            "dtype": str(d.waveform.dtype),
            "sample_rate": d.sample_rate,
            "duration_s": d.duration_s,
        }
    raise KuriError(f"unknown data type {type(d).__name__}")


@lib_app.command("thumbnail")
def thumbnail_cmd(
    ref: Annotated[str, typer.Argument(help="MODALITY:ID or COLLECTION/MODALITY:ID.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="PNG file to write.")],
    data_dir: DataDirOpt = None,
) -> None:
    """Write a behavior's thumbnail (frame / spectrogram / joint plot) to a PNG file."""
    from kuri_customizer import paths

    r = BehaviorRef.parse(ref)
    with _open(data_dir) as lib:
        src = lib.thumbnail(r)
    try:
        paths.atomic_write_bytes(output.expanduser(), src.read_bytes())
    except OSError as exc:
        raise KuriError(f"{output}: cannot write the thumbnail ({exc.strerror})") from exc
    typer.echo(str(output))


@lib_app.command("import")
def import_cmd(
    path: Annotated[Path, typer.Argument(help="A folder (searched recursively) or one file.")],
    modality: Annotated[str, typer.Option("--modality", "-m", help="visual, auditory or kinetic.")],
    collection: Annotated[str, typer.Option("--collection", "-c", help="Collection name.")],
    tags: Annotated[
        Path | None, typer.Option("--tags", help="CSV: file, tags (';' or ',').")
    ] = None,
    ids: Annotated[Path | None, typer.Option("--ids", help="CSV mapping file -> id.")] = None,
    timeout: Annotated[float, typer.Option("--timeout", help="Seconds per file.")] = 30.0,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Import a folder of media as a named collection (broken files are reported, skipped)."""
    from kuri_customizer.library.importers import check_import_source, import_collection

    check_import_source(path, resolve_data_dir(data_dir), timeout_s=timeout)  # before a build
    with _open(data_dir, progress=not json_out) as lib:
        report = import_collection(
            lib,
            path,
            modality=modality,
            collection=collection,
            tags_csv=tags,
            ids_csv=ids,
            timeout_s=timeout,
        )
    if json_out:
        print_json(report.to_json())
    else:
        for f, why in report.skipped:
            typer.echo(f"skipped {f}: {why}", err=True)
        typer.echo(
            f"{collection}/{report.modality.value}: {len(report.imported)} imported, "
            f"{len(report.skipped)} skipped, {len(report.removed)} removed"
        )
    if not report.imported and report.skipped:
        raise typer.Exit(1)


@lib_app.command("tags")
def tags_cmd(
    modality: Annotated[str, typer.Option("--modality", "-m", help="visual, auditory or kinetic.")],
    collection: CollectionFilterOpt = None,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Tags of a modality with their counts, most frequent first."""
    with _open(data_dir, progress=not json_out) as lib:
        _check_collection(lib, collection)
        tags = lib.all_tags(parse_modality(modality), collection=collection)
    if json_out:
        print_json([{"tag": t, "count": n} for t, n in tags])
        return
    width = shutil.get_terminal_size((80, 20)).columns
    line = ""
    for t, n in tags:
        item = f"{t}({n}) "
        if len(line) + len(item) > width:
            typer.echo(line.rstrip())
            line = ""
        line += item
    if line:
        typer.echo(line.rstrip())


@lib_app.command("remove")
def remove_cmd(
    collection: Annotated[str, typer.Argument(help="An imported collection's name.")],
    modality: ModalityOpt = None,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Delete an imported collection (or one modality of it) and its cached data."""
    from kuri_customizer.errors import NotFoundError
    from kuri_customizer.library.importers import remove_collection

    with _open(data_dir, progress=not json_out) as lib:
        n = remove_collection(lib, collection, modality=modality)
    if n == 0:
        raise NotFoundError(f"collection {collection!r}: nothing to remove")
    if json_out:
        print_json({"collection": collection, "removed": n})
    else:
        typer.echo(f"{collection}: removed {n} behaviors")
