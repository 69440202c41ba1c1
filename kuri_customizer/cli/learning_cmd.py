"""Commands of the learning area: ``train`` feature models and ``embed`` the library.

    kuri-customizer train --modality kinetic --method clea --dim 16 --source study \\
        --study ../shared/clea-study --epochs 300 --json
    kuri-customizer train --modality all --method ae --source local --user alice
    kuri-customizer embed --model population.kinetic.all.clea.d16 --json
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from kuri_customizer.cli.common import DataDirOpt, JsonOpt, print_json, resolve_data_dir
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.names import (
    MODALITIES,
    SIGNALS,
    Modality,
    Signal,
    parse_modality,
    parse_signal,
)

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


def _modalities(text: str) -> list[Modality]:
    return list(MODALITIES) if text == "all" else [parse_modality(text, field="--modality")]


def _signals(text: str) -> list[Signal | None]:
    if text == "all":
        return [None]
    if text == "each":
        return list(SIGNALS)
    return [parse_signal(text, field="--signal")]


def train_cmd(
    modality: Annotated[
        str, typer.Option("--modality", help="visual, auditory, kinetic or all.")
    ] = "kinetic",
    signal: Annotated[
        str, typer.Option("--signal", help="A signal, 'all' (one model for all signals) or 'each'.")
    ] = "all",
    method: Annotated[
        str, typer.Option("--method", help="random, ae, vae, clea, clea+ae or clea+vae.")
    ] = "clea",
    dim: Annotated[int, typer.Option("--dim", help="Feature size d (8, 16, 32, 64, 128).")] = 16,
    source: Annotated[str, typer.Option("--source", help="study, local or both.")] = "study",
    study: Annotated[
        Path | None, typer.Option("--study", help="The study data folder (for study/both).")
    ] = None,
    collection: Annotated[
        str | None,
        typer.Option(
            "--collection",
            help="Collection holding the study's visual/auditory ids (default study).",
        ),
    ] = None,
    user: Annotated[
        str | None, typer.Option("--user", help="Local sets of this user only.")
    ] = None,
    epochs: Annotated[
        int, typer.Option("--epochs", help="Training budget in epochs (load-independent).")
    ] = 100,
    max_steps: Annotated[
        int | None,
        typer.Option("--max-steps", help="Also stop after this many optimizer steps in all."),
    ] = None,
    selection: Annotated[
        str,
        typer.Option(
            "--selection",
            help="Weights kept: val (best held-out triplet accuracy, early stopping after "
            "--patience; warns when that is the untrained state) or last (after the budget).",
        ),
    ] = "val",
    max_cpu_seconds: Annotated[
        float | None,
        typer.Option("--max-cpu-seconds", help="Optional cap per model in CPU seconds."),
    ] = None,
    nproc: Annotated[int, typer.Option("--nproc", help="Processes (DDP, gloo, CPU).")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    queries: Annotated[
        bool, typer.Option("--queries/--no-queries", help="Train on 3-option query sets too.")
    ] = True,
    patience: Annotated[
        int,
        typer.Option("--patience", help="With --selection val: early-stopping patience (0 = off)."),
    ] = 30,
    threads: Annotated[int, typer.Option("--threads", help="Torch threads per process.")] = 2,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Train feature models (CLEA and its baselines) and save them as new model versions."""
    import torch
    from tqdm import tqdm

    from kuri_customizer.learning.features.encoders import METHODS
    from kuri_customizer.learning.features.pipeline import train_model
    from kuri_customizer.library import open_library

    if method not in METHODS:  # checked before --study, which it would otherwise be blamed on
        raise ValidationError(f"--method: unknown {method!r}; expected one of {', '.join(METHODS)}")
    torch.set_num_threads(max(1, threads))
    if selection not in ("last", "val"):
        raise ValidationError(f"--selection: expected last or val, got {selection!r}")
    if source not in ("study", "local", "both"):
        raise ValidationError(f"--source: unknown {source!r}; expected study, local or both")
    if source in ("study", "both") and study is None:
        raise KuriError("--study DIR: needed with --source study/both (the study data folder)")
    if study is not None and not (study / "exploration" / "plays_and_options.csv").is_file():
        raise KuriError(
            f"--study {study}: not a study folder (expected exploration/plays_and_options.csv in it)"
        )
    root = resolve_data_dir(data_dir)
    lib = open_library(root, build=True, progress=not json_out)
    results: list[dict[str, Any]] = []
    combos = [(m, s) for m in _modalities(modality) for s in _signals(signal)]
    for m, s in combos:
        label = f"{m.value}/{s.value if s else 'all'} {method} d={dim}"
        bar = tqdm(total=epochs, desc=label, disable=json_out, unit="epoch", leave=True)

        def progress(epoch: int, total: int, metrics: dict, bar: Any = bar) -> None:
            bar.n = epoch
            acc = metrics.get("val_acc")
            bar.set_postfix(val_acc=f"{acc:.3f}" if acc == acc and acc is not None else "-")
            bar.refresh()

        try:
            _, summary = train_model(
                root, lib, modality=m, method=method, dim=dim, signal=s, source=source,
                study_dir=study, user=user, include_queries=queries, collection=collection,
                epochs=epochs, nproc=nproc, seed=seed, patience=patience, progress=progress,
                selection=selection, max_steps=max_steps, max_seconds=max_cpu_seconds,
                table=_needed_inputs(root, lib, m, source, collection, quiet=json_out),
            )  # fmt: skip
        except KuriError as exc:
            if len(combos) == 1:
                raise
            # several models asked for: one without data is skipped, the rest still train
            results.append(
                {"modality": m.value, "signal": s.value if s else "all", "skipped": str(exc)}
            )
            if not json_out:
                typer.echo(f"skipped {label}: {exc}", err=True)
            continue
        finally:
            bar.close()
        results.append(summary)
        if not json_out:
            mt = summary["metrics"]
            acc = mt["val_acc"]
            typer.echo(
                f"saved {summary['name']} v{summary['version']}: val triplet accuracy "
                f"{'-' if acc is None else f'{acc:.3f}'} (untrained "
                f"{'-' if mt['initial_val_acc'] is None else format(mt['initial_val_acc'], '.3f')}),"
                f" {summary['sets']['train']} train / {summary['sets']['val']} val sets,"
                f" {mt['steps']} steps, {mt['cpu_seconds']:.1f} CPU s ({mt['wall_seconds']:.1f} s wall)"
            )
            if mt.get("selected_untrained"):
                typer.echo(
                    f"warning: {label}: the kept weights are the untrained ones (epoch 0 had the "
                    "best validation accuracy); this model equals `random`",
                    err=True,
                )
    if json_out:
        print_json(results)


def _needed_inputs(
    root: Path,
    lib: LibraryReader,
    modality: Modality,
    source: str,
    collection: str | None,
    *,
    quiet: bool,
) -> Any:
    """Encoder inputs of the items a run can use, computed with a progress bar.

    A ``study`` run needs only the collection its ids resolve in (the built-in kinetic items, or
    the imported ``study`` collection); other sources need the whole modality. A cached table of
    the whole modality is reused when present.
    """
    from kuri_customizer.evaluation.features import subset_inputs
    from kuri_customizer.learning.study import DEFAULT_COLLECTIONS

    if source == "study":
        where = collection or DEFAULT_COLLECTIONS[modality]
        refs = lib.refs(modality, collection=where)
        if not refs:
            raise KuriError(
                f"--source study: the study's {modality.value} ids resolve in collection {where!r}, "
                "which is empty; import the study's assets with their ids (`kuri-customizer library "
                "import DIR --collection study --ids ...`) or pass --collection"
            )
    else:
        refs = lib.refs(modality)
    return subset_inputs(root, lib, modality, list(refs), progress=not quiet)


def embed_cmd(
    model: Annotated[
        str | None,
        typer.Option("--model", help="Model NAME, NAME@N or file; default: the features in use."),
    ] = None,
    modality: Annotated[
        str | None, typer.Option("--modality", help="Modality (when --model is not given).")
    ] = None,
    user: Annotated[
        str | None, typer.Option("--user", help="Use this user's model by default.")
    ] = None,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Also write refs + features to this .npz.")
    ] = None,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Embed the whole library with a feature model (cached; refreshed when the model changes)."""
    import numpy as np

    from kuri_customizer import paths
    from kuri_customizer.learning.features.embeddings import default_model, library_embeddings
    from kuri_customizer.learning.features.models import load_model
    from kuri_customizer.library import open_library

    root = resolve_data_dir(data_dir)
    if model is None and modality is None:
        raise KuriError("embed: give --model NAME or --modality M")
    fm = load_model(root, model) if model is not None else None  # fails fast on a bad name
    lib = open_library(root, build=True, progress=not json_out)
    if fm is None:
        fm = default_model(root, lib, parse_modality(str(modality), field="--modality"), user=user)
    t0 = time.perf_counter()
    refs, feats = library_embeddings(root, lib, fm.modality, fm)
    seconds = time.perf_counter() - t0
    if output is not None:
        buf = io.BytesIO()
        np.savez(buf, feats=feats, refs=np.array([str(r) for r in refs]))
        paths.atomic_write_bytes(output, buf.getvalue())
    info = {
        "model": fm.name,
        "version": fm.version,
        "key": fm.key,
        "modality": fm.modality.value,
        "count": len(refs),
        "dim": int(feats.shape[1]) if feats.ndim == 2 else fm.dim,
        "seconds": round(seconds, 3),
        "output": str(output) if output else None,
    }
    if json_out:
        print_json(info)
    else:
        typer.echo(
            f"{info['count']} {info['modality']} behaviors embedded with {fm.key} (d={info['dim']}) in {seconds:.1f} s"
        )


def models_cmd(data_dir: DataDirOpt = None, json_out: JsonOpt = False) -> None:
    """List the feature models and their versions."""
    from kuri_customizer.learning.features.models import list_models

    rows = list_models(resolve_data_dir(data_dir))
    if json_out:
        print_json(rows)
        return
    if not rows:
        typer.echo("no feature models yet (kuri-customizer train ...)")
    for r in rows:
        acc = r["val_acc"]
        typer.echo(
            f"{r['name']}  v{r['current']}  ({len(r['versions'])} versions)  val_acc={'-' if acc is None else f'{acc:.3f}'}"
        )


def register(app: typer.Typer) -> None:
    """Add ``train``, ``embed`` and ``models`` to the CLI."""
    app.command("train")(train_cmd)
    app.command("embed")(embed_cmd)
    app.command("models")(models_cmd)
