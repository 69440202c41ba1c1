"""The find task's people, their finals and their evidence: one (population, modality) as data.

    data = study_find_data(lib, table, study_dir, Modality.KINETIC)      # real designers
    data = simulated_find_data(lib, table, Modality.VISUAL)               # known-truth users

Evidence is defined by exclusion (the study's table has no timestamps): a person's presented
search lists for the signal that do **not** contain their final f (the explored items as
tries), and their 3-option answers for the signal whose options do not contain f
(:func:`_pieces_for`). :mod:`kuri_customizer.evaluation.find` replays it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation.attributes import recipe_attributes
from kuri_customizer.evaluation.datasets import library_texts
from kuri_customizer.evaluation.simulated import PopulationModel, simulate_population
from kuri_customizer.learning.study import (
    DEFAULT_COLLECTIONS,
    ExplorationSet,
    load_explorations,
    load_final_signals,
    load_queries,
)
from kuri_customizer.names import BUILTIN, BehaviorRef, Modality, Signal

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


@dataclass(frozen=True)
class Piece:
    """One piece of evidence: a presented list with its tries, or a 3-option answer."""

    kind: str
    """``try`` (a search list; ``explored`` were tried) or ``answer`` (a quick choice)."""
    options: tuple[BehaviorRef, ...]
    """Every option shown, in order."""
    explored: tuple[BehaviorRef, ...] = ()
    """Tried options (``try``)."""
    choice: BehaviorRef | None = None
    """The chosen option (``answer``); None = "none of these"."""


@dataclass(frozen=True)
class FindCase:
    """One person × signal with a finalized behavior ``target`` in the modality."""

    user: str
    """``study:7`` or ``sim:3``."""
    signal: Signal
    modality: Modality
    target: BehaviorRef
    """The finalized behavior f."""
    pieces: tuple[Piece, ...]
    """The evidence pool; none of its options is ``target``."""
    shown: bool
    """f appeared in one of this person's lists or queries for the signal (else it was never
    shown to them in a recorded list: found some other way)."""


@dataclass
class FindData:
    """Everything one find-rank run of one (population, modality) needs."""

    population: str
    """``study`` or ``simulated``."""
    modality: Modality
    refs: list[BehaviorRef]
    """The whole modality's items (row order of ``x`` and of every feature matrix)."""
    x: np.ndarray
    """Encoder inputs, shape (N, *input shape)."""
    cases: list[FindCase]
    finals: dict[str, dict[Signal, BehaviorRef]]
    """Every person's finalized behaviors of this modality (the population's exemplars)."""
    sets: list[Any]
    """Every person's presented sets (``learning.study.ExplorationSet``) — training data."""
    folds: dict[str, int]
    """person → fold."""
    tags: list[tuple[str, ...]] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)
    attributes: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)


def assign_folds(people: Sequence[str], n_folds: int, *, seed: int) -> dict[str, int]:
    """Grouped folds: a seeded permutation of the people cut into ``n_folds`` near-equal groups."""
    ppl = sorted(set(people))
    if n_folds < 2:
        raise KuriError(f"--folds: expected ≥ 2, got {n_folds}")
    n = min(n_folds, len(ppl))
    order = np.random.default_rng(seed).permutation(len(ppl))
    return {ppl[int(j)]: int(k * n // len(ppl)) for k, j in enumerate(order)}


def _pieces_for(
    target: BehaviorRef,
    lists: Sequence[tuple[tuple[BehaviorRef, ...], tuple[BehaviorRef, ...]]],
    answers: Sequence[tuple[tuple[BehaviorRef, ...], BehaviorRef | None]],
    known: set[BehaviorRef],
) -> tuple[tuple[Piece, ...], bool]:
    """Evidence pieces without ``target``; and whether ``target`` was in any list or answer."""
    pieces: list[Piece] = []
    shown = False
    for explored, ignored in lists:
        opts = tuple(dict.fromkeys(r for r in (*explored, *ignored) if r in known))
        if target in explored or target in ignored:
            shown = True
            continue
        tried = tuple(r for r in dict.fromkeys(explored) if r in known)
        if tried:
            pieces.append(Piece("try", opts, tried))
    for options, choice in answers:
        if target in options:
            shown = True
            continue
        opts = tuple(dict.fromkeys(r for r in options if r in known))
        if len(opts) == len(options) and len(opts) >= 2:
            pieces.append(Piece("answer", opts, choice=choice))
    return tuple(pieces), shown


def study_find_data(
    lib: LibraryReader,
    table: Any,
    study_dir: Path,
    modality: Modality,
    *,
    folds: int = 6,
    seed: int = 0,
) -> FindData:
    """Study 1's designers as find-rank cases (kinetic ids are builtin ids; visual / auditory
    ids resolve in the ``study`` collection).

    Raises:
        KuriError: when the study's items of ``modality`` are not in the library.
    """

    collection = DEFAULT_COLLECTIONS[modality]
    refs = list(table.refs)
    known = set(refs)
    if not any(r.collection == collection for r in refs):
        raise KuriError(
            f"{modality.value}: the study's assets are not in the library (collection "
            f"{collection!r} is empty); import them with the study's ids to run find-rank on "
            f"real {modality.value} data"
        )
    sets = [s for s in load_explorations(study_dir) if s.modality is modality]
    queries = [q for q in load_queries(study_dir) if q.modality is modality]
    finals_rows = load_final_signals(study_dir)

    def ref(i: int) -> BehaviorRef:
        return BehaviorRef(collection, modality, int(i))

    finals: dict[str, dict[Signal, BehaviorRef]] = {}
    missing = 0
    for f in finals_rows:
        v = f.get(modality)
        if v is None:
            continue
        if ref(v) not in known:
            missing += 1
            continue
        finals.setdefault(f"study:{f.pid}", {})[f.signal] = ref(v)
    people = sorted({f"study:{f.pid}" for f in finals_rows} | {s.user for s in sets})
    fold_of = assign_folds(people, folds, seed=seed)
    cases = []
    for user, per in sorted(finals.items(), key=lambda kv: int(kv[0].split(":")[1])):
        pid = int(user.split(":")[1])
        for sig, target in sorted(per.items(), key=lambda kv: list(Signal).index(kv[0])):
            lists = [
                (s.explored, s.ignored)
                for s in sets
                if s.user == user and s.signal is sig and s.kind == "search"
            ]
            shown_in_query_sets = any(
                target in s.options
                for s in sets
                if s.user == user and s.signal is sig and s.kind == "query"
            )
            answers = [
                (
                    tuple(ref(i) for i in q.options),
                    None if q.choice is None else ref(q.options[q.choice]),
                )
                for q in queries
                if q.pid == pid and q.signal is sig
            ]
            pieces, shown = _pieces_for(target, lists, answers, known)
            cases.append(
                FindCase(user, sig, modality, target, pieces, shown or shown_in_query_sets)
            )
    tags, texts = library_texts(lib, refs)
    notes = [
        f"{len(cases)} designer × signal cases with a final {modality.value} behavior "
        f"({sum(not c.pieces for c in cases)} with no evidence; {sum(not c.shown for c in cases)} "
        f"whose final was in none of their recorded lists); {len(sets)} presented sets; "
        f"{len(fold_of)} designers in {len(set(fold_of.values()))} folds"
    ]
    if missing:
        notes.append(f"{missing} finals not in the library were left out")
    return FindData("study", modality, refs, table.x, cases, finals, sets, fold_of, tags, texts,
                    notes=notes)  # fmt: skip


def simulated_find_data(
    lib: LibraryReader,
    table: Any,
    modality: Modality,
    *,
    n_designers: int = 24,
    folds: int = 6,
    seed: int = 0,
    world_seed: int = 1000,
) -> FindData:
    """A simulated study 1 on the builtin library (:mod:`kuri_customizer.evaluation.simulated`):
    each designer's final for a signal is the best item, by their own utility, among those
    they tried (as in :func:`kuri_customizer.evaluation.datasets.simulated_dataset`)."""

    refs = list(table.refs)
    if not refs or any(r.collection != BUILTIN for r in refs):
        raise KuriError(f"simulated {modality.value}: expects an input table of builtin items")
    lib_refs, A, _ = recipe_attributes(lib, modality, collection=BUILTIN)
    pos = {r: i for i, r in enumerate(lib_refs)}
    A = A[[pos[r] for r in refs]]
    world = PopulationModel.create(A.shape[1], seed=world_seed)
    pop = simulate_population(
        A, list(range(len(refs))), modality, model=world, n_users=n_designers, seed=seed + 1
    )
    users = {(u.pid, u.signal): u for u in pop.users}
    best: dict[tuple[int, Signal], tuple[float, int]] = {}
    for s in pop.sets:
        u = users[(s.pid, s.signal)]
        for i in s.explored:
            val = float(u.utility(i))
            if (s.pid, s.signal) not in best or val > best[(s.pid, s.signal)][0]:
                best[(s.pid, s.signal)] = (val, i)

    sets = [
        ExplorationSet(f"sim:{s.pid}", s.signal, modality, tuple(refs[i] for i in s.explored),
                     tuple(refs[i] for i in s.ignored), s.kind, k)
        for k, s in enumerate(pop.sets)
    ]  # fmt: skip
    finals: dict[str, dict[Signal, BehaviorRef]] = {}
    for (pid, sig), (_, i) in best.items():
        finals.setdefault(f"sim:{pid}", {})[sig] = refs[i]
    known = set(refs)
    cases = []
    for pid in sorted({p for p, _ in best}):
        for sig in Signal:
            if (pid, sig) not in best:
                continue
            target = refs[best[(pid, sig)][1]]
            lists = [
                (s.explored, s.ignored)
                for s in sets
                if s.user == f"sim:{pid}" and s.signal is sig and s.kind == "search"
            ]
            answers = [
                (tuple(refs[i] for i in q.options),
                 None if q.choice is None else refs[q.options[q.choice]])
                for q in pop.queries if q.pid == pid and q.signal is sig
            ]  # fmt: skip
            pieces, shown = _pieces_for(target, lists, answers, known)
            cases.append(FindCase(f"sim:{pid}", sig, modality, target, pieces, shown))
    fold_of = assign_folds([f"sim:{p}" for p in range(1, n_designers + 1)], folds, seed=seed)
    tags, texts = library_texts(lib, refs)
    notes = [f"{n_designers} simulated designers x 4 signals; {len(cases)} cases"]
    return FindData("simulated", modality, refs, table.x, cases, finals, sets, fold_of, tags,
                    texts, attributes=A, notes=notes)  # fmt: skip
