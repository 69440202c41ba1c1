"""``kuri-customizer evaluate --task find``: find-rank tables (kuri_customizer.evaluation.find).

    kuri-customizer evaluate --task find --study ../shared/clea-study --population study \\
        --modality kinetic --out find-out/
    kuri-customizer evaluate --task find --quick --out find-quick/

Trained fold models' features are cached under the data directory (``cache/find-rank/``), so a
rerun with the same settings skips training.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import typer

from kuri_customizer.cli.common import resolve_data_dir
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.names import Modality, parse_modality


def evaluate_find(
    *,
    out: Path,
    study: Path | None,
    population: str,
    modality: str | None,
    methods: str | None,
    epochs: int | None,
    patience: int | None,
    recon_epochs: int | None,
    max_cases: int | None,
    sim_items: int | None,
    quick: bool,
    threads: int,
    data_dir: Path | None,
    command: str = "",
) -> None:
    """Parse the options, run every part, write the report."""
    import torch

    from kuri_customizer import paths
    from kuri_customizer.evaluation.find import FIND_METHODS, FindSettings, quick_find_settings
    from kuri_customizer.evaluation.find_report import write_find_report
    from kuri_customizer.evaluation.find_task import run_find_task

    torch.set_num_threads(threads)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KuriError(f"--out {out}: cannot create the folder ({exc.strerror})") from exc
    pops = {"both": ("study", "simulated"), "study": ("study",), "simulated": ("simulated",)}
    if population not in pops:
        raise ValidationError(
            f"--population: expected simulated, study or both, got {population!r}"
        )
    s = quick_find_settings() if quick else FindSettings()
    changes: dict = {}
    if methods is not None:
        ms = tuple(m.strip() for m in methods.replace(" ", ",").split(",") if m.strip())
        bad = [m for m in ms if m not in FIND_METHODS]
        if bad or not ms:
            raise ValidationError(
                f"--methods: unknown {', '.join(bad) or '(none)'}; expected some of {', '.join(FIND_METHODS)}"
            )
        changes["methods"] = ms
    for name, flag, value, lo in (("epochs", "--epochs", epochs, 0), ("patience", "--patience", patience, 0),
                                  ("recon_epochs", "--recon-epochs", recon_epochs, 0),
                                  ("max_cases", "--participants", max_cases, 1)):  # fmt: skip
        if value is not None:
            if value < lo:
                raise ValidationError(f"{flag}: must be ≥ {lo}, got {value}")
            changes[name] = value
    s = dataclasses.replace(s, **changes)
    mods = (
        (parse_modality(modality, field="--modality"),)
        if modality is not None
        else (
            (Modality.KINETIC,) if quick else (Modality.KINETIC, Modality.VISUAL, Modality.AUDITORY)
        )
    )
    populations = pops[population]
    if quick and population == "both":
        populations = ("study", "simulated") if study is not None else ("simulated",)
    if "study" in populations and study is None:
        if population == "both":
            populations = ("simulated",)
            typer.echo("note: no --study DIR; find-rank on simulated users only", err=True)
        else:
            raise KuriError("--population study needs --study DIR (the study's folder)")
    if study is not None and not (Path(study) / "exploration").is_dir():
        raise KuriError(f"--study {study}: not the study's folder (no exploration/ in it)")
    home = resolve_data_dir(data_dir)
    results, skipped = run_find_task(
        s, data_dir=home, study_dir=study, populations=populations, modalities=mods,
        sim_items=sim_items if sim_items is not None else (300 if quick else None),
        sim_designers=8 if quick else 24, cache_dir=paths.cache_dir(home) / "find-rank",
        log=lambda msg: typer.echo(msg, err=True),
    )  # fmt: skip
    for msg in skipped:
        typer.echo(f"skipped: {msg}", err=True)
    if not results:
        raise KuriError("nothing was evaluated: " + "; ".join(skipped or ["no dataset"]))
    files = write_find_report(results, out, command=command)
    cpu = sum(r.cpu_seconds for r in results) / 60
    typer.echo(
        f"wrote {len(files)} files to {out} (CPU {cpu:.1f} min); see {out / 'find_report.md'}"
    )
