"""``kuri-customizer evaluate``: the CLEA paper's evaluation on real study data and simulated users.

    kuri-customizer evaluate --study ../shared/clea-study --population study --modality kinetic --out eval/
    kuri-customizer evaluate --quick --out eval-quick/

Writes CSVs of every number, Markdown tables (methods × dims per modality), PNG plots and a
summary with p-values into ``--out`` (see docs/evaluation.md).
"""

from __future__ import annotations

import dataclasses
import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from kuri_customizer.cli.common import DataDirOpt, resolve_data_dir
from kuri_customizer.cli.find_task import evaluate_find
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.names import parse_modality


def _csv_list(text: str | None, *, field: str) -> list[str]:
    if text is None:
        return []
    items = [t.strip() for t in text.replace(" ", ",").split(",") if t.strip()]
    if not items:
        raise ValidationError(f"{field}: expected a comma-separated list")
    return items


def evaluate(
    out: Annotated[Path, typer.Option("--out", help="Folder for the results (created).")],
    merge: Annotated[
        list[Path] | None,
        typer.Option(
            "--merge",
            help="Join earlier output folders (e.g. method subsets run in parallel) into --out.",
        ),
    ] = None,
    study: Annotated[
        Path | None,
        typer.Option("--study", help="The study's folder, or a `study export` folder."),
    ] = None,
    population: Annotated[
        str, typer.Option("--population", help="simulated, study or both.")
    ] = "both",
    modality: Annotated[
        str | None,
        typer.Option("--modality", help="visual, auditory or kinetic (default: all)."),
    ] = None,
    methods: Annotated[
        str | None,
        typer.Option(
            "--methods",
            help="Comma-separated: random,ae,vae,clea,clea+ae,clea+vae,tags,text,oracle.",
        ),
    ] = None,
    dims: Annotated[
        str | None, typer.Option("--dims", help="Feature sizes, e.g. 8,16,32,64,128.")
    ] = None,
    seeds: Annotated[
        int | None, typer.Option("--seeds", help="Seeded 70/30 splits per participant.")
    ] = None,
    protocol: Annotated[
        str,
        typer.Option(
            "--protocol",
            help="default (ours), authors-code (the published pipeline's choices) or both.",
        ),
    ] = "default",
    epochs: Annotated[
        int | None, typer.Option("--epochs", help="Epochs of the triplet methods (the budget).")
    ] = None,
    recon_epochs: Annotated[
        int | None, typer.Option("--recon-epochs", help="Epochs of ae / vae (the budget).")
    ] = None,
    max_steps: Annotated[
        int | None, typer.Option("--max-steps", help="Also cap optimizer steps per model.")
    ] = None,
    selection: Annotated[
        str | None,
        typer.Option(
            "--selection",
            help="last (weights after the budget; default) or val (best held-out designers' "
            "triplet accuracy; a pick of the untrained state is flagged).",
        ),
    ] = None,
    patience: Annotated[
        int | None,
        typer.Option("--patience", help="With --selection val: early-stopping patience (epochs)."),
    ] = None,
    min_steps: Annotated[
        int | None,
        typer.Option("--min-steps", help="Flag a trained method with fewer optimizer steps."),
    ] = None,
    max_train_seconds: Annotated[
        float | None,
        typer.Option(
            "--max-train-seconds",
            help="Optional cap per model in CPU seconds (results then depend on CPU speed).",
        ),
    ] = None,
    queries: Annotated[
        int | None, typer.Option("--queries", help="Queries per alignment curve.")
    ] = None,
    participants: Annotated[
        int | None,
        typer.Option("--participants", help="Evaluate at most this many per modality."),
    ] = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="A small run (≤ 5 min): simulated kinetic.")
    ] = False,
    sim_items: Annotated[
        int | None,
        typer.Option(
            "--sim-items", help="Simulated runs: a seeded subset of this many builtin items."
        ),
    ] = None,
    noise_seeds: Annotated[
        int | None, typer.Option("--noise-seeds", help="Noise draws per participant and ε.")
    ] = None,
    threads: Annotated[
        int, typer.Option("--threads", help="torch threads (1 is fastest for these small models).")
    ] = 1,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
    task: Annotated[
        str,
        typer.Option(
            "--task",
            help="paper (the CLEA paper's metrics) or find (find-rank: where a person's final "
            "behavior lands in the suggestions; docs/evaluation.md).",
        ),
    ] = "paper",
    data_dir: DataDirOpt = None,
) -> None:
    """Run the paper's evaluation (completeness, simplicity, minimality, explainability, noise,
    time weighting) and write CSV / Markdown / PNG results; ``--task find`` runs find-rank."""

    if task not in ("paper", "find"):
        raise ValidationError(f"--task: expected paper or find, got {task!r}")
    if task == "find":
        evaluate_find(
            out=out, study=study, population=population, modality=modality, methods=methods,
            epochs=epochs, patience=patience, recon_epochs=recon_epochs, max_cases=participants,
            sim_items=sim_items, quick=quick, threads=threads, data_dir=data_dir,
            command=_command(),
        )  # fmt: skip
        return

    import torch

    from kuri_customizer.evaluation.features import ALL_METHODS
    from kuri_customizer.evaluation.report import merge_results, side_by_side, write_report
    from kuri_customizer.evaluation.runner import EvalSettings, quick_settings, run_evaluation

    torch.set_num_threads(threads)
    try:  # fail on a bad --out now, not after the whole evaluation has run
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KuriError(f"--out {out}: cannot create the folder ({exc.strerror})") from exc
    if merge:
        merged = merge_results(list(merge))
        files = write_report(merged, out, command=_command())
        typer.echo(side_by_side(merged))
        typer.echo(f"merged {len(merge)} runs: wrote {len(files)} files to {out}")
        return
    protos = {"default": ("default",), "authors-code": ("authors-code",),
              "both": ("default", "authors-code")}  # fmt: skip
    if protocol not in protos:
        raise ValidationError(
            f"--protocol: expected default, authors-code or both, got {protocol!r}"
        )
    if selection is not None and selection not in ("last", "val"):
        raise ValidationError(f"--selection: expected last or val, got {selection!r}")
    pops = {"both": ("study", "simulated"), "study": ("study",), "simulated": ("simulated",)}
    if population not in pops:
        raise ValidationError(
            f"--population: expected simulated, study or both, got {population!r}"
        )
    base = quick_settings() if quick else EvalSettings()
    changes: dict = {"protocols": protos[protocol]}
    if quick and population != "both" or not quick:
        changes["populations"] = pops[population]
    if modality is not None:
        changes["modalities"] = (parse_modality(modality, field="--modality"),)
    if methods is not None:
        ms = tuple(_csv_list(methods, field="--methods"))
        bad = [m for m in ms if m not in ALL_METHODS]
        if bad:
            raise ValidationError(
                f"--methods: unknown {', '.join(bad)}; expected some of {', '.join(ALL_METHODS)}"
            )
        changes["methods"] = ms
    if dims is not None:
        try:
            ds = tuple(int(d) for d in _csv_list(dims, field="--dims"))
        except ValueError:
            raise ValidationError(f"--dims: expected integers, got {dims!r}") from None
        if any(not 1 <= d <= 1024 for d in ds):
            raise ValidationError("--dims: each must be 1-1024")
        changes["dims"] = ds
    for name, flag, value, lo in (
        ("seeds", "--seeds", seeds, 1),
        ("n_queries", "--queries", queries, 1),
        ("max_participants", "--participants", participants, 1),
        ("noise_seeds", "--noise-seeds", noise_seeds, 1),
        ("sim_items", "--sim-items", sim_items, 10),
    ):
        if value is not None:
            if value < lo:
                raise ValidationError(f"{flag}: must be ≥ {lo}, got {value}")
            changes[name] = value
    train = base.train
    tchanges = {
        k: v
        for k, v in (
            ("epochs", epochs),
            ("recon_epochs", recon_epochs),
            ("patience", patience),
            ("max_seconds", max_train_seconds),
            ("max_steps", max_steps),
            ("selection", selection),
            ("min_steps", min_steps),
        )
        if v is not None
    }
    if tchanges:
        train = dataclasses.replace(train, **tchanges)  # type: ignore[arg-type]
        changes["train"] = train
    settings = dataclasses.replace(base, **changes)
    if "study" in settings.populations and study is None:
        if population == "both":
            settings = dataclasses.replace(settings, populations=("simulated",))
            typer.echo("note: no --study DIR; evaluating simulated populations only", err=True)
        else:
            raise KuriError(
                "--population study needs --study DIR (the study's folder or a `study export` folder)"
            )
    if study is not None and not study.is_dir():
        raise KuriError(f"--study {study}: not a folder")
    home = resolve_data_dir(data_dir)
    results = run_evaluation(
        settings, data_dir=home, study_dir=study, progress=not no_progress,
        log=lambda msg: typer.echo(msg, err=True),
    )  # fmt: skip
    if not results.parts:
        raise KuriError("nothing was evaluated: " + "; ".join(results.skipped or ["no dataset"]))
    files = write_report(results, out, command=_command())
    for skipped in results.skipped:
        typer.echo(f"skipped: {skipped}", err=True)
    typer.echo(side_by_side(results))
    typer.echo(
        f"wrote {len(files)} files to {out} ({results.seconds / 60:.1f} min wall, "
        f"{results.cpu_seconds / 60:.1f} min CPU); see {out / 'report.md'}"
    )


def _command() -> str:
    """The command line that produced the results (for the report)."""
    args = sys.argv[1:]
    if args and args[0] == "evaluate":
        return "kuri-customizer " + " ".join(shlex.quote(a) for a in args)
    return ""


def register(app: typer.Typer) -> None:
    """Add ``evaluate`` to the CLI."""
    app.command("evaluate")(evaluate)
