"""What one evaluation runs on: the items, the training sets and the evaluation participants.

    ds = study_dataset(lib, table, study_dir, Modality.KINETIC)        # real data
    ds = simulated_dataset(lib, table, Modality.VISUAL, seed=0)        # known-truth population
    ds = export_dataset(lib, table, export_dir, Modality.KINETIC)      # `study export` output

Training sets: for the study, every distinct presented set of the exploration table for the
modality, search lists *and* 3-option query sets (the published table holds both); 25 % of the
designers (seeded) are held out as validation for early stopping.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.evaluation.attributes import recipe_attributes
from kuri_customizer.evaluation.protocol import EvalParticipant
from kuri_customizer.evaluation.ranking import load_rankings, participant_pairs
from kuri_customizer.evaluation.simulated import (
    PopulationModel,
    SimulatedUser,
    simulate_population,
    simulate_rankings,
)
from kuri_customizer.learning.features.data import index_sets, split_by_user
from kuri_customizer.learning.features.textfeatures import behavior_text
from kuri_customizer.learning.features.triplets import IndexedSet
from kuri_customizer.learning.study import (
    DEFAULT_COLLECTIONS,
    ExplorationSet,
    load_explorations,
    load_final_signals,
)
from kuri_customizer.names import (
    BUILTIN,
    BehaviorRef,
    Modality,
    Signal,
    parse_modality,
    parse_signal,
)

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


@dataclass
class Dataset:
    """Everything an evaluation of one (population, modality) needs."""

    population: str
    """``study``, ``simulated`` or ``export``."""
    modality: Modality
    refs: list[BehaviorRef]
    """Item of each row."""
    x: np.ndarray
    """Encoder inputs, shape (N, *input shape)."""
    tags: list[tuple[str, ...]]
    texts: list[str]
    train_sets: list[Any]
    """``IndexedSet`` rows (training)."""
    val_sets: list[Any]
    """``IndexedSet`` rows of held-out designers (validation)."""
    participants: list[EvalParticipant]
    train_times: list[float] | None = None
    """Timestamp of each training set (simulated / exported data only)."""
    train_users: list[str] = field(default_factory=list)
    """Who produced each training set."""
    attributes: np.ndarray | None = None
    """Known-truth attributes (simulated only), shape (N, a)."""
    notes: list[str] = field(default_factory=list)
    """What was dropped or assumed."""


def _index_and_split(sets: Sequence[Any], table: Any, *, seed: int) -> tuple[list, list, int, int]:

    indexed = index_sets(sets, table)
    train, val, _ = split_by_user(indexed.sets, val_fraction=0.25, seed=seed)
    return train, val, indexed.dropped_refs, indexed.dropped_sets


def library_texts(
    lib: LibraryReader, refs: Sequence[BehaviorRef]
) -> tuple[list[tuple[str, ...]], list[str]]:
    """Per ref, its tags and what the text model reads for it
    (:func:`~kuri_customizer.learning.features.textfeatures.behavior_text`)."""
    tags, texts = [], []
    for b in lib.get_many(refs):
        tags.append(tuple(b.tags))
        texts.append(behavior_text(b.name, b.tags))
    return tags, texts


def study_dataset(
    lib: LibraryReader, table: Any, study_dir: Path, modality: Modality, *, seed: int = 0
) -> Dataset:
    """The study's designers (training) and ranking participants (evaluation) for a modality.

    Kinetic study ids are builtin ids; visual / auditory ids resolve in the ``study``
    collection (imported with the study's numbering).

    Raises:
        KuriError: when the study's items are not in the library (the message says what to
            import).
    """

    collection = DEFAULT_COLLECTIONS[modality]
    refs = list(table.refs)
    row = {r: i for i, r in enumerate(refs)}
    if not any(r.collection == collection and r.modality is modality for r in refs):
        raise KuriError(
            f"{modality.value}: the study's assets are not in the library (collection "
            f"{collection!r} is empty); import them with the study's ids to evaluate on real "
            f"{modality.value} data"
        )
    sets = [s for s in load_explorations(study_dir) if s.modality is modality]
    train, val, dropped_refs, dropped_sets = _index_and_split(sets, table, seed=seed)
    finals = load_final_signals(study_dir)
    notes = [
        f"{len(sets)} distinct presented sets (search + query); {dropped_refs} options not in the library; {dropped_sets} sets gave no triplet"
    ]
    parts = []
    for p in load_rankings(study_dir, modality=modality):
        try:
            rows = {i: row[BehaviorRef(collection, modality, i)] for i in p.items}
        except KeyError as exc:
            notes.append(f"participant {p.pid}: item {exc} not in the library; skipped")
            continue
        pairs = np.vectorize(rows.__getitem__)(participant_pairs(p))
        ex = sorted(
            {row[BehaviorRef(collection, modality, e)] for f in finals if f.signal is p.signal
             for e in [f.get(modality)] if e is not None and BehaviorRef(collection, modality, e) in row}
        )  # fmt: skip
        parts.append(
            EvalParticipant(
                f"study:{p.pid}", p.signal, modality, pairs, rows[p.favorite], tuple(ex)
            )
        )
    tags, texts = library_texts(lib, refs)
    return Dataset("study", modality, refs, table.x, tags, texts, train, val, parts,
                   train_users=[s.user for s in train], notes=notes)  # fmt: skip


def simulated_dataset(
    lib: LibraryReader,
    table: Any,
    modality: Modality,
    *,
    seed: int = 0,
    n_designers: int = 24,
    n_participants: int = 14,
    world_seed: int = 1000,
) -> Dataset:
    """A simulated study on the builtin library: designers train, other people evaluate.

    The training population (seed ``seed + 1``) and the evaluation population (seed
    ``seed + 2``) share one world (``world_seed``); each evaluation participant designs one
    signal (cycled through the four). A designer's final signal (the exemplars) is the best
    item, by their own utility, among the items they tried for that signal.
    """

    refs = list(table.refs)
    if not refs or any(r.collection != BUILTIN for r in refs):
        raise KuriError(f"simulated {modality.value}: expects an input table of builtin items only")
    lib_refs, A, _ = recipe_attributes(lib, modality, collection=BUILTIN)
    pos = {r: i for i, r in enumerate(lib_refs)}
    A = A[[pos[r] for r in refs]]
    ids = list(range(len(refs)))  # rows double as ids inside the simulation
    world = PopulationModel.create(A.shape[1], seed=world_seed)
    pop = simulate_population(A, ids, modality, model=world, n_users=n_designers, seed=seed + 1)
    rng = np.random.default_rng(seed + 2)
    signals = list(Signal)
    people = [
        SimulatedUser(A, signal=signals[k % 4], rng=rng, model=world, pid=1000 + k)
        for k in range(n_participants)
    ]
    rankings = simulate_rankings(people, n_items=len(A), seed=seed + 3)
    best: dict[tuple[int, Signal], tuple[float, int]] = {}
    for s in pop.sets:
        user = next(u for u in pop.users if u.pid == s.pid and u.signal is s.signal)
        for i in s.explored:
            u = float(user.utility(i))
            if (s.pid, s.signal) not in best or u > best[(s.pid, s.signal)][0]:
                best[(s.pid, s.signal)] = (u, i)
    parts = [
        EvalParticipant(
            f"sim:{r.user.pid}", r.user.signal, modality, participant_pairs(r.trials), r.favorite,
            tuple(sorted({i for (_, sig), (_, i) in best.items() if sig is r.user.signal})),
        )
        for r in rankings
    ]  # fmt: skip
    # The simulation speaks in rows of the table: index its sets directly, keeping each time.

    indexed, time_of = [], {}
    for s in pop.sets:
        ex = sorted(set(s.explored))
        ig = sorted(set(s.ignored) - set(ex))
        item = IndexedSet(
            np.array(ex, dtype=np.int64), np.array(ig, dtype=np.int64), f"sim:{s.pid}"
        )
        if item.can_sample:
            indexed.append(item)
            time_of[id(item)] = s.time
    train, val, _ = split_by_user(indexed, val_fraction=0.25, seed=seed)
    times = [time_of[id(t)] for t in train]
    tags, texts = library_texts(lib, refs)
    return Dataset("simulated", modality, refs, table.x, tags, texts, train, val, parts,
                   train_times=times, train_users=[t.user for t in train], attributes=A,
                   notes=[f"{n_designers} simulated designers x 4 signals, {len(pop.sets)} presented sets; {n_participants} evaluation participants"])  # fmt: skip


def _split_refs(text: str, *, field: str) -> tuple[BehaviorRef, ...]:
    return tuple(
        BehaviorRef.parse(t, field=field) for t in text.replace(",", ";").split(";") if t.strip()
    )


def export_dataset(
    lib: LibraryReader, table: Any, export_dir: Path, modality: Modality, *, seed: int = 0
) -> Dataset:
    """The tool's own ``study export`` CSVs (docs/data-schema.md) as an evaluation dataset.

    Training: ``presented_sets.csv`` (with times). Evaluation: each (user, signal) of
    ``rankings.csv`` with a ranking of this modality; favorite = best item of the last trial;
    exemplars = the other users' ``final_signals.csv`` choices for the same signal.
    """

    root = Path(export_dir)
    ps_path, rk_path, fs_path = (
        root / "presented_sets.csv",
        root / "rankings.csv",
        root / "final_signals.csv",
    )
    for p in (ps_path, rk_path):
        if not p.is_file():
            raise KuriError(
                f"{p}: not found; expected the output of `kuri-customizer study export`"
            )
    sets, times = [], []
    with ps_path.open(newline="", encoding="utf-8") as fh:
        for n, r in enumerate(csv.DictReader(fh), start=2):
            try:
                if parse_modality(r["modality"]) is not modality:
                    continue
                ex = _split_refs(r["explored"], field=f"{ps_path} line {n}: explored")
                ig = _split_refs(r["ignored"], field=f"{ps_path} line {n}: ignored")
                sets.append(ExplorationSet(r["user"], parse_signal(r["signal"]), modality, ex, ig,
                                         "query" if r.get("context", "") == "query" else "search", n))  # fmt: skip
                times.append(float(r["time"] or 0.0))
            except (KeyError, ValueError) as exc:
                raise ValidationError(f"{ps_path} line {n}: malformed row ({exc})") from None

    row = {r: i for i, r in enumerate(table.refs)}
    indexed = index_sets(sets, table)
    time_of = {
        s.user + str(sorted(row[x] for x in s.explored if x in row)): t
        for s, t in zip(sets, times, strict=True)
    }
    train = list(indexed.sets)
    train_times = [
        time_of.get(s.user + str(sorted(int(i) for i in s.explored)), 0.0) for s in train
    ]
    finals: dict[Signal, list[tuple[str, BehaviorRef]]] = {}
    if fs_path.is_file():
        with fs_path.open(newline="", encoding="utf-8") as fh:
            for r in csv.DictReader(fh):
                v = (r.get(modality.value) or "").strip()
                if v and v != "none":
                    finals.setdefault(parse_signal(r["signal"]), []).append(
                        (r["user"], BehaviorRef.parse(v))
                    )
    trials: dict[tuple[str, Signal], dict[str, list[tuple[int, BehaviorRef]]]] = {}
    with rk_path.open(newline="", encoding="utf-8") as fh:
        for n, r in enumerate(csv.DictReader(fh), start=2):
            try:
                if parse_modality(r["modality"]) is not modality:
                    continue
                key = (r["user"], parse_signal(r["signal"]))
                trials.setdefault(key, {}).setdefault(r["ranking_id"], []).append(
                    (int(r["position"]), BehaviorRef.parse(r["ref"]))
                )
            except (KeyError, ValueError) as exc:
                raise ValidationError(f"{rk_path} line {n}: malformed row ({exc})") from None
    parts = []
    for (user, sig), by_id in sorted(trials.items(), key=lambda kv: (kv[0][0], kv[0][1].value)):
        ranked = [
            [ref for _, ref in sorted(v)]
            for _, v in sorted(by_id.items(), key=lambda kv: int(kv[0]))
        ]
        if not all(all(ref in row for ref in t) for t in ranked) or not ranked:
            continue
        rows = [[row[ref] for ref in t] for t in ranked]
        exemplars = tuple(
            sorted({row[ref] for u, ref in finals.get(sig, []) if u != user and ref in row})
        )
        parts.append(
            EvalParticipant(
                f"user:{user}", sig, modality, participant_pairs(rows), rows[-1][-1], exemplars
            )
        )
    tags, texts = library_texts(lib, list(table.refs))
    return Dataset("export", modality, list(table.refs), table.x, tags, texts, train, [], parts,
                   train_times=train_times, train_users=[s.user for s in train])  # fmt: skip


def is_export_dir(path: Path) -> bool:
    """True when ``path`` holds ``study export`` output rather than the study's own files."""
    return (Path(path) / "presented_sets.csv").is_file() and not (
        Path(path) / "exploration"
    ).is_dir()
