"""``evaluate --task find``: every (population, modality) asked for, and study 2's rankers.

    results, skipped = run_find_task(FindSettings(), data_dir=home, study_dir=study,
                                     populations=("study",), modalities=(Modality.KINETIC,))

For the ``study`` population each modality gives two results: study 1's designers
(:func:`kuri_customizer.evaluation.find.run_find`) and study 2's ranking participants
(:mod:`kuri_customizer.evaluation.find_ranking`, population ``ranking``: the fixed methods
only — study 2's people are in no study-1 fold).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation.find import (
    FOLDED,
    ORDERINGS,
    FeatureCache,
    FindResult,
    FindSettings,
    find_prior,
    method_features,
    run_find,
)
from kuri_customizer.evaluation.find_data import FindData, simulated_find_data, study_find_data
from kuri_customizer.evaluation.find_ranking import ranking_cases, run_ranking_find
from kuri_customizer.learning.features.inputs import library_inputs, table_from_data
from kuri_customizer.learning.study import DEFAULT_COLLECTIONS
from kuri_customizer.library import open_library
from kuri_customizer.library.build import write_records
from kuri_customizer.names import BUILTIN, Modality

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


def _study_table(data_dir: Path, lib: LibraryReader, modality: Modality) -> Any:
    """Inputs of the items the study's ids resolve to (builtin kinetic, or the ``study``
    collection for visual / auditory)."""

    collection = DEFAULT_COLLECTIONS[modality]
    if not lib.refs(modality, collection=collection):
        raise KuriError(
            f"the study's {modality.value} assets are not in the library (collection "
            f"{collection!r} is empty); import them under their study ids, e.g. "
            f"`kuri-customizer library import DIR --modality {modality.value} --collection "
            f"study --ids ...`"
        )
    table = library_inputs(data_dir, lib, modality)
    keep = [i for i, r in enumerate(table.refs) if r.collection == collection]
    return type(table)(modality, tuple(table.refs[i] for i in keep), table.x[keep], table.version)


def _builtin_table(
    data_dir: Path, lib: LibraryReader, modality: Modality, n_items: int | None
) -> Any:
    """Inputs of the builtin items: all (cached on disk), or a seeded subset of ``n_items``
    computed now (only those items are loaded)."""

    refs = list(lib.refs(modality, collection=BUILTIN))
    if not refs:
        raise KuriError(
            f"the builtin {modality.value} library is empty; run `kuri-customizer library build`"
        )
    if n_items and n_items < len(refs):
        pick = np.sort(np.random.default_rng(0).choice(len(refs), n_items, replace=False))
        chosen = [refs[int(i)] for i in pick]
        return table_from_data(modality, chosen, [lib.load(r) for r in chosen], version=lib.version)
    table = library_inputs(data_dir, lib, modality)
    keep = [i for i, r in enumerate(table.refs) if r.is_builtin]
    return type(table)(modality, tuple(table.refs[i] for i in keep), table.x[keep], table.version)


def run_find_task(
    settings: FindSettings,
    *,
    data_dir: Path,
    study_dir: Path | None,
    populations: Sequence[str] = ("study", "simulated"),
    modalities: Sequence[Modality] = (Modality.KINETIC, Modality.VISUAL, Modality.AUDITORY),
    sim_items: int | None = None,
    sim_designers: int = 24,
    cache_dir: Path | None = None,
    log: Callable[[str], None] | None = None,
    ranking: bool = True,
) -> tuple[list[FindResult], list[str]]:
    """``evaluate --task find``: every (population, modality) asked for.

    Returns:
        (results, skipped parts with the reason).
    """

    say = log or (lambda _m: None)
    lib = open_library(data_dir, build=False, progress=False)
    out: list[FindResult] = []
    skipped: list[str] = []
    try:
        for m in modalities:
            src = lib.source(m)
            if (
                lib.source_version(BUILTIN, m) != src.version
                or lib.count(m, collection=BUILTIN) == 0
            ):
                say(f"building the builtin {m.value} catalog records")
                write_records(lib, src)
        for pop in populations:
            for m in modalities:
                try:
                    if pop == "study":
                        if study_dir is None:
                            raise KuriError("no --study DIR")
                        data = study_find_data(lib, _study_table(data_dir, lib, m), study_dir, m,
                                               folds=settings.folds, seed=settings.seed)  # fmt: skip
                    else:
                        table = _builtin_table(data_dir, lib, m, sim_items)
                        data = simulated_find_data(lib, table, m, n_designers=sim_designers,
                                                   folds=settings.folds, seed=settings.seed)  # fmt: skip
                except KuriError as exc:
                    skipped.append(f"{pop}/{m.value}: {exc}")
                    say(f"skipped {pop}/{m.value}: {exc}")
                    continue
                methods = settings.methods + (
                    ("oracle",) if pop == "simulated" and "oracle" not in settings.methods else ()
                )
                s = dataclasses.replace(settings, methods=methods)
                out.append(
                    run_find(data, s, lib=lib, cache_dir=cache_dir, progress=say, data_dir=data_dir)
                )
                say(f"{pop}/{m.value}: {len(data.cases)} cases ranked")
                if pop == "study" and study_dir is not None and ranking:
                    try:
                        out.append(ranking_find(data, s, lib=lib, study_dir=study_dir,
                                                cache_dir=cache_dir, data_dir=data_dir,
                                                progress=say))  # fmt: skip
                    except KuriError as exc:
                        skipped.append(f"ranking/{m.value}: {exc}")
                        say(f"skipped ranking/{m.value}: {exc}")
    finally:
        lib.close()
    return out, skipped


def ranking_find(
    data: FindData,
    s: FindSettings,
    *,
    lib: LibraryReader,
    study_dir: Path,
    cache_dir: Path | None,
    data_dir: Path | None,
    progress: Callable[[str], None] | None = None,
) -> FindResult:
    """Study 2's ranking participants of ``data``'s modality.

    Raises:
        KuriError: no ranking results in ``study_dir``, or no participant of the modality
            whose items are all in ``data`` (the reason says which).
    """

    cases, notes = ranking_cases(study_dir, data.modality, known=set(data.refs), seed=s.seed)
    if not cases:
        raise KuriError(
            f"none of the {len(notes)} study-2 {data.modality.value} participants has every "
            "ranked item in the library"
            if notes
            else f"no study-2 participant ranked {data.modality.value} behaviors"
        )
    if s.max_cases:
        cases = cases[: s.max_cases]
    cache = FeatureCache(cache_dir)
    memo: dict[str, Any] = {}
    methods = tuple(m for m in s.methods if m not in FOLDED and m != "oracle")
    feats_of = {
        m: method_features(data, m, None, s, lib=lib, cache=cache, memo=memo)[0]
        for m in methods
        if m not in ORDERINGS
    }
    res = run_ranking_find(data, cases, dataclasses.replace(s, methods=methods),
                           feats_of=feats_of, prior=find_prior(data_dir, lib, s),
                           progress=progress)  # fmt: skip
    res.notes = [
        f"{len(cases)} study-2 participants; pairs holding the favorite removed "
        f"(median {int(np.median([c.n_removed for c in cases]))} of 100 each); the population "
        "is study 1's 25 designers' finals; folded methods are not run here",
        *notes,
    ]
    return res
