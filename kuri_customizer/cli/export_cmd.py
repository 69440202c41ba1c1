"""Export for deployment and the user's data in and out.

kuri-customizer signals set --user alice --signal searching --kinetic kinetic:1337 --visual none
kuri-customizer signals show --user alice --json
kuri-customizer export --user alice -o alice-bundle [--zip]
kuri-customizer validate alice-bundle
kuri-customizer import-signals alice-bundle --user alice
kuri-customizer study export --out csv/ [--user alice]
kuri-customizer study merge p1/ p2/ --out merged/
kuri-customizer user list [--json]
kuri-customizer user delete alice --yes
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Annotated, Any

import typer

from kuri_customizer.cli.common import DataDirOpt, JsonOpt, print_json, resolve_data_dir
from kuri_customizer.errors import KuriError, NotFoundError, ValidationError
from kuri_customizer.names import MODALITIES, SIGNALS, BehaviorRef, Modality, parse_signal

UserOpt = Annotated[str, typer.Option("--user", "-u", help="User name.")]
RefOpt = Annotated[
    str | None,
    typer.Option(help="Behavior reference (kinetic:1337, study/auditory:5) or 'none'."),
]

signals_app = typer.Typer(help="Set or show a user's finalized signals.", no_args_is_help=True)
study_app = typer.Typer(help="Researchers' data: CSV export and merging.", no_args_is_help=True)
user_app = typer.Typer(help="List or delete user profiles.", no_args_is_help=True)


def _choice(text: str | None, modality: Modality) -> tuple[bool, BehaviorRef | None]:
    if text is None:
        return False, None
    if text.strip().lower() in ("none", "null", "-"):
        return True, None
    ref = BehaviorRef.parse(text, field=f"--{modality.value}")
    if ref.modality is not modality:
        raise ValidationError(
            f"--{modality.value}: {ref} is a {ref.modality.value} behavior; expected "
            f"{modality.value}"
        )
    return True, ref


def signals_set(
    user: UserOpt,
    signal: Annotated[str, typer.Option(help="idle, searching, has_item or has_info.")],
    visual: RefOpt = None,
    auditory: RefOpt = None,
    kinetic: RefOpt = None,
    data_dir: DataDirOpt = None,
) -> None:
    """Finalize behaviors of one signal (the same finalization the app does)."""
    from kuri_customizer.store import Store

    sig = parse_signal(signal, field="--signal")
    per: dict[Modality, BehaviorRef | None] = {}
    for modality, text in zip(MODALITIES, (visual, auditory, kinetic), strict=True):
        given, ref = _choice(text, modality)
        if given:
            per[modality] = ref
    if not per:
        raise ValidationError("signals set: give at least one of --visual, --auditory, --kinetic")
    root = resolve_data_dir(data_dir)
    _check_refs(root, [r for r in per.values() if r is not None])
    with Store.open(root) as store:
        store.finalize_many(user, {sig: per})
    for modality, ref in per.items():
        typer.echo(f"{user}: {sig.value}.{modality.value} = {ref if ref is not None else 'none'}")


def _check_refs(root: Path, refs: list[BehaviorRef]) -> None:
    """Refuse refs the library does not hold: an imported collection that is not there, or a
    behavior missing from a collection that is (a builtin catalog not built yet cannot tell;
    the bundle export checks again)."""
    if not refs:
        return
    from kuri_customizer.library import open_library

    lib = open_library(root, build=False, progress=False)
    try:
        for ref in refs:
            if lib.count(ref.modality, collection=ref.collection) > 0:
                lib.get(ref)
            elif not ref.is_builtin:
                have = sorted(
                    {
                        c["collection"]
                        for c in lib.collections()
                        if c["modality"] == ref.modality.value
                    }
                    - {"builtin"}
                )
                listed = ", ".join(have) if have else "none"
                raise NotFoundError(
                    f"{ref}: no {ref.modality.value} collection {ref.collection!r} in the library "
                    f"(imported {ref.modality.value} collections: {listed}); import it first "
                    "with `kuri-customizer library import`"
                )
    finally:
        lib.close()


def signals_show(user: UserOpt, data_dir: DataDirOpt = None, json: JsonOpt = False) -> None:
    """Show a user's current choice per signal and modality."""
    from kuri_customizer.store import Store

    with Store.open(resolve_data_dir(data_dir)) as store:
        name = store.user(user, create=False).name
        finals = store.final_signals(name)
    table = {
        s.value: {
            m.value: (
                None
                if m not in finals.get(s, {})
                else ("none" if finals[s][m] is None else str(finals[s][m]))
            )
            for m in MODALITIES
        }
        for s in SIGNALS
    }
    if json:
        print_json({"user": name, "signals": table})
        return
    typer.echo(f"{'signal':<10} {'visual':<22} {'auditory':<22} {'kinetic':<22}")
    for s, per in table.items():
        cells = [per[m.value] or "-" for m in MODALITIES]
        typer.echo(f"{s:<10} " + " ".join(f"{c:<22}" for c in cells))


def export(
    user: UserOpt,
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="Bundle folder (or .zip file with --zip)."),
    ] = None,
    zip: Annotated[bool, typer.Option("--zip", help="Write one .zip file.")] = False,
    data_dir: DataDirOpt = None,
) -> None:
    """Write the deployment bundle of a user's finalized signals (atomic)."""
    from kuri_customizer.export.bundle import export_bundle
    from kuri_customizer.export.userdata import default_export_path

    root = resolve_data_dir(data_dir)
    target = output or default_export_path(root, user, zip=zip)
    path = export_bundle(root, user, target, zip=zip)
    typer.echo(str(path))


def validate(
    path: Annotated[Path, typer.Argument(help="Bundle folder, .zip or signals.json.")],
    json: JsonOpt = False,
) -> None:
    """Check a bundle: schema, files, joint ranges (errors) and velocity limits (warnings)."""
    from kuri_customizer.export.validate import problems_json, validate_bundle

    problems = validate_bundle(path)
    errors = sum(p.is_error for p in problems)
    if json:
        typer.echo(problems_json(problems))
    else:
        for p in problems:
            typer.echo(str(p), err=p.is_error)
        if not errors:
            typer.echo(f"{path}: 0 errors, {len(problems)} warnings (ok)")
    if errors:
        # A KuriError (exit 2): cli.main does not pass typer.Exit codes on.
        raise KuriError(f"{path}: {errors} errors, {len(problems) - errors} warnings")


def import_signals(
    path: Annotated[Path, typer.Argument(help="Bundle folder, .zip or signals.json.")],
    user: UserOpt,
    data_dir: DataDirOpt = None,
) -> None:
    """Make a bundle's signals the user's current choices, to continue editing."""
    from kuri_customizer.export.userdata import import_signals as run

    choices = run(resolve_data_dir(data_dir), path, user)
    n = sum(r is not None for per in choices.values() for r in per.values())
    typer.echo(f"{user}: imported {n} behaviors for {len(choices)} signals from {path}")


def study_export(
    out: Annotated[Path, typer.Option("--out", help="Folder for the CSVs.")],
    user: Annotated[str | None, typer.Option("--user", "-u", help="Only this user.")] = None,
    data_dir: DataDirOpt = None,
) -> None:
    """Write everything logged as CSVs (see docs/data-schema.md)."""
    from kuri_customizer.export.userdata import study_export as run

    counts = run(resolve_data_dir(data_dir), out, user=user)
    for name, n in counts.items():
        typer.echo(f"{out / name}: {n} rows")


def study_merge(
    sources: Annotated[list[Path], typer.Argument(help="Data directories to combine.")],
    out: Annotated[Path, typer.Option("--out", help="Target data directory.")],
    json: JsonOpt = False,
) -> None:
    """Combine several participants' data directories (users renamed on conflict)."""
    from kuri_customizer.export.userdata import study_merge as run

    report = run(sources, out)
    if json:
        print_json(report)
        return
    for r in report:
        note = f" (renamed: {r['user']!r} was taken)" if r["renamed"] else ""
        typer.echo(f"{r['source']}: {r['user']} -> {r['as']}{note}")
    typer.echo(f"{out}: merged {len(report)} users from {len(sources)} directories")


def user_list(data_dir: DataDirOpt = None, json: JsonOpt = False) -> None:
    """List user profiles with their event counts."""

    from kuri_customizer.store import Store

    with Store.open(resolve_data_dir(data_dir)) as store:
        rows: list[dict[str, Any]] = []
        for u in store.list_users():
            counts = store.counts(u.name)
            rows.append(
                {
                    "name": u.name,
                    "created": dt.datetime.fromtimestamp(u.created, dt.timezone.utc).isoformat(),
                    "presented_sets": counts["presented_sets"],
                    "tries": counts["tries"],
                    "finalized": len(
                        [m for per in store.final_signals(u.name).values() for m in per]
                    ),
                }
            )
    if json:
        print_json(rows)
        return
    if not rows:
        typer.echo("no users yet")
    for r in rows:
        typer.echo(
            f"{r['name']}: {r['presented_sets']} presented sets, {r['tries']} tries, "
            f"{r['finalized']}/12 finalized (since {r['created'][:10]})"
        )


def user_delete(
    name: Annotated[str, typer.Argument(help="User to delete.")],
    yes: Annotated[bool, typer.Option("--yes", "-y", help="Do not ask for confirmation.")] = False,
    data_dir: DataDirOpt = None,
) -> None:
    """Delete a user: every row in the database and every file of theirs."""
    from kuri_customizer.export.userdata import delete_user
    from kuri_customizer.store import Store

    root = resolve_data_dir(data_dir)
    with Store.open(root) as store:
        store.user(name, create=False)  # NotFoundError before asking
    if not yes and not typer.confirm(f"Delete user {name!r} and all their data?", default=False):
        raise KuriError(f"user delete: {name!r} not deleted (not confirmed; pass --yes)")
    rows, files = delete_user(root, name)
    typer.echo(f"deleted user {name!r}: {sum(rows.values())} rows, {len(files)} files/folders")


def register(app: typer.Typer) -> None:
    """Add this area's commands to app."""
    app.command("export")(export)
    app.command("validate")(validate)
    app.command("import-signals")(import_signals)
    signals_app.command("set")(signals_set)
    signals_app.command("show")(signals_show)
    app.add_typer(signals_app, name="signals")
    study_app.command("export")(study_export)
    study_app.command("merge")(study_merge)
    app.add_typer(study_app, name="study")
    user_app.command("list")(user_list)
    user_app.command("delete")(user_delete)
    app.add_typer(user_app, name="user")
