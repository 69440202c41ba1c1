"""Loaders of the CLEA study's exploration data (``clea-study/exploration/``).

The study's files are read from wherever the user keeps them (``--study DIR``); they are never
copied into this package. Three tables:

- ``plays_and_options.csv``: one row per *played* behavior, holding the list it was played
  from split into explored and ignored ids. The table repeats each presented set once per
  explored item (2,078 rows, 608 distinct by pid, type, signal, explored, ignored), and five
  rows carry the wrong modality label (:data:`MISLABELLED_LINES`). :func:`load_explorations`
  de-duplicates and fixes both.
- ``queries.csv``: answers to the 3-option queries (:func:`load_queries`).
- ``final_signals.csv``: the designers' final signals, ``-2`` = modality left out
  (:func:`load_final_signals`).

Study ids are per modality. Kinetic study ids are the built-in kinetic ids; visual and auditory
study ids only mean something in a collection imported with the study's numbering, so the
mapping is explicit (``collections``; default ``study`` for both).

Example::

    sets = load_explorations(Path("../shared/clea-study"))
    kinetic = [s for s in sets if s.modality is Modality.KINETIC and s.kind == "search"]
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.names import (
    BUILTIN,
    BehaviorRef,
    Modality,
    Signal,
    parse_modality,
    parse_signal,
)

EXPLORATIONS_FILE = Path("exploration") / "plays_and_options.csv"
QUERIES_FILE = Path("exploration") / "queries.csv"
FINAL_SIGNALS_FILE = Path("exploration") / "final_signals.csv"

MISLABELLED_LINES: dict[int, Modality] = {
    1035: Modality.KINETIC,
    1305: Modality.AUDITORY,
    1344: Modality.AUDITORY,
    1542: Modality.AUDITORY,
    2005: Modality.AUDITORY,
}
"""File line (1 = header) → the modality the row really holds (docs/clea.md, "Training data")."""

DEFAULT_COLLECTIONS: dict[Modality, str] = {
    Modality.KINETIC: BUILTIN,
    Modality.VISUAL: "study",
    Modality.AUDITORY: "study",
}
"""Where study ids resolve by default: kinetic ids are builtin ids; visual and auditory ids
need a collection imported with the study's numbering (``library import ... --collection study
--ids ...``)."""

KINDS = ("search", "query")

N_TRIALS = 10
"""Study 2: trials per participant."""
PER_TRIAL = 5
"""Study 2: items ranked per trial."""
SUPER_TRIALS = (4, 9)
"""Study 2: 0-based indices of the super rankings (the best of earlier trials)."""


@dataclass(frozen=True)
class ExplorationSet:
    """One list of options a person saw, split into what they tried and what they ignored
    (the learning view; the store's event row is
    :class:`kuri_customizer.store.records.PresentedSet`)."""

    user: str
    """Who saw it: ``study:14`` for a study designer, else the local user's name."""
    signal: Signal
    """The signal being designed."""
    modality: Modality
    """The modality of every option."""
    explored: tuple[BehaviorRef, ...]
    """Options the person tried (played on the robot), in file order."""
    ignored: tuple[BehaviorRef, ...]
    """Options shown and not tried."""
    kind: str = "search"
    """``search`` (a result list of ≤ 100) or ``query`` (a 3-option query)."""
    line: int = 0
    """First file line of the set (study data) or the store's presented-set id (local data)."""

    @property
    def size(self) -> int:
        """Number of options shown."""
        return len(self.explored) + len(self.ignored)

    @property
    def options(self) -> tuple[BehaviorRef, ...]:
        """Every option shown: explored then ignored."""
        return self.explored + self.ignored

    @property
    def pid(self) -> int | None:
        """The study participant id, or None for a local user."""
        if self.user.startswith("study:"):
            return int(self.user.split(":", 1)[1])
        return None


@dataclass(frozen=True)
class StudyQueryAnswer:
    """One answered 3-option query of study 1, in study ids (the store's event row is
    :class:`kuri_customizer.store.records.QueryAnswer`)."""

    pid: int
    """Designer id."""
    signal: Signal
    """The signal being designed."""
    modality: Modality
    """The options' modality."""
    options: tuple[int, ...]
    """The three study ids shown."""
    choice: int | None
    """Index 0-2 of the chosen option, or None for "none of these" (the file's 3)."""


@dataclass(frozen=True)
class FinalSignal:
    """One designer's final choice for one signal (study ids; None = modality left out)."""

    pid: int
    """Designer id."""
    signal: Signal
    """The signal."""
    visual: int | None
    """Visual study id, or None (the file's -2)."""
    auditory: int | None
    """Auditory study id, or None."""
    kinetic: int | None
    """Kinetic study id (= builtin kinetic id), or None."""
    time: float
    """Seconds into the session."""

    def get(self, modality: Modality) -> int | None:
        """The id chosen for ``modality``."""
        return {
            Modality.VISUAL: self.visual,
            Modality.AUDITORY: self.auditory,
            Modality.KINETIC: self.kinetic,
        }[modality]


def _file(study_dir: Path, rel: Path) -> Path:
    path = Path(study_dir) / rel
    if not path.is_file():
        raise NotFoundError(
            f"{path}: study file not found; pass --study DIR pointing at the study data"
        )
    return path


def _ids(text: str, *, path: Path, line: int, field: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValidationError(
            f"{path} line {line}: {field} must be comma-separated integer ids, got {text[:40]!r}"
        ) from None


def _rows(path: Path, required: Iterable[str]) -> list[tuple[int, dict[str, str]]]:
    """(file line, row) pairs; file line 1 is the header."""
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in required if c not in (reader.fieldnames or [])]
        if missing:
            raise ValidationError(f"{path}: missing column(s) {', '.join(missing)}")
        out = []
        for row in reader:
            # line_num counts physical lines read so far: the row's last line.
            out.append((reader.line_num, row))
    return out


def count_exploration_rows(study_dir: Path) -> int:
    """Number of data rows of ``plays_and_options.csv`` (the study: 2,078)."""
    return len(_rows(_file(study_dir, EXPLORATIONS_FILE), ("pid", "type")))


def load_explorations(
    study_dir: Path,
    *,
    dedupe: bool = True,
    fix_labels: bool = True,
    collections: Mapping[Modality, str] | None = None,
) -> list[ExplorationSet]:
    """Load the study's presented sets.

    Args:
        study_dir: the study folder (holds ``exploration/plays_and_options.csv``).
        dedupe: keep one set per distinct (pid, type, signal, explored, ignored) (the study:
            608 of 2,078 rows), in first-appearance order; False keeps every row.
        fix_labels: relabel the five rows of :data:`MISLABELLED_LINES`.
        collections: modality → collection the study ids resolve in
            (default :data:`DEFAULT_COLLECTIONS`).

    Returns:
        The presented sets; ``kind`` is ``query`` for the sets that are a 3-option query of
        ``queries.csv`` (same designer, modality, signal and options), else ``search``.

    Raises:
        NotFoundError: the file is missing.
        ValidationError: a malformed row (file and line named).
    """
    path = _file(study_dir, EXPLORATIONS_FILE)
    cols = {**DEFAULT_COLLECTIONS, **dict(collections or {})}
    query_keys: set[tuple[int, Modality, Signal, tuple[int, ...]]] | None = None
    qpath = Path(study_dir) / QUERIES_FILE
    if qpath.is_file():
        query_keys = {
            (q.pid, q.modality, q.signal, tuple(sorted(q.options))) for q in load_queries(study_dir)
        }
    seen: set[tuple] = set()
    out: list[ExplorationSet] = []
    for line, row in _rows(path, ("pid", "type", "signal", "explored", "ignored")):
        try:
            pid = int(row["pid"])
        except ValueError:
            raise ValidationError(f"{path} line {line}: pid must be an integer") from None
        modality = parse_modality(row["type"], field=f"{path} line {line}: type")
        if fix_labels and line in MISLABELLED_LINES:
            modality = MISLABELLED_LINES[line]
        signal = parse_signal(row["signal"], field=f"{path} line {line}: signal")
        explored = _ids(row["explored"], path=path, line=line, field="explored")
        ignored = _ids(row["ignored"], path=path, line=line, field="ignored")
        if not explored:
            raise ValidationError(f"{path} line {line}: explored must list at least one id")
        key = (pid, modality, signal, explored, ignored)
        if dedupe and key in seen:
            continue
        seen.add(key)
        options = tuple(sorted(explored + ignored))
        if query_keys is not None:
            is_query = (pid, modality, signal, options) in query_keys
        else:
            is_query = len(options) == 3
        col = cols[modality]
        out.append(
            ExplorationSet(
                user=f"study:{pid}",
                signal=signal,
                modality=modality,
                explored=tuple(BehaviorRef(col, modality, i) for i in explored),
                ignored=tuple(BehaviorRef(col, modality, i) for i in ignored),
                kind="query" if is_query else "search",
                line=line,
            )
        )
    return out


def load_queries(study_dir: Path) -> list[StudyQueryAnswer]:
    """Load ``queries.csv`` (study: 1,035 answers); choice 3 ("none of these") → None."""
    path = _file(study_dir, QUERIES_FILE)
    out = []
    for line, row in _rows(path, ("signal", "type", "query", "choice", "pid")):
        options = _ids(row["query"], path=path, line=line, field="query")
        if len(options) != 3:
            raise ValidationError(f"{path} line {line}: query must hold 3 ids, got {len(options)}")
        try:
            choice = int(row["choice"])
            pid = int(row["pid"])
        except ValueError:
            raise ValidationError(f"{path} line {line}: choice and pid must be integers") from None
        if not 0 <= choice <= 3:
            raise ValidationError(f"{path} line {line}: choice must be 0-3, got {choice}")
        out.append(
            StudyQueryAnswer(
                pid=pid,
                signal=parse_signal(row["signal"], field=f"{path} line {line}: signal"),
                modality=parse_modality(row["type"], field=f"{path} line {line}: type"),
                options=options,
                choice=None if choice == 3 else choice,
            )
        )
    return out


def load_final_signals(study_dir: Path) -> list[FinalSignal]:
    """Load ``final_signals.csv`` (study: 100 rows = 25 designers × 4 signals)."""
    path = _file(study_dir, FINAL_SIGNALS_FILE)
    out = []
    for line, row in _rows(path, ("time", "signal", "visual", "auditory", "kinetic", "pid")):
        try:
            vals = [int(float(row[m])) for m in ("visual", "auditory", "kinetic")]
            pid = int(row["pid"])
            time = float(row["time"])
        except ValueError:
            raise ValidationError(
                f"{path} line {line}: visual/auditory/kinetic/pid must be integers, time a number"
            ) from None
        v, a, k = (None if x == -2 else x for x in vals)
        out.append(
            FinalSignal(
                pid=pid,
                signal=parse_signal(row["signal"], field=f"{path} line {line}: signal"),
                visual=v,
                auditory=a,
                kinetic=k,
                time=time,
            )
        )
    return out


def filter_sets(
    sets: Iterable[ExplorationSet],
    *,
    modality: Modality | None = None,
    signal: Signal | None = None,
    kinds: Iterable[str] = KINDS,
    users: Iterable[str] | None = None,
) -> list[ExplorationSet]:
    """The sets matching every given criterion (None = any)."""
    kind_set = set(kinds)
    user_set = None if users is None else set(users)
    return [
        s
        for s in sets
        if (modality is None or s.modality is modality)
        and (signal is None or s.signal is signal)
        and s.kind in kind_set
        and (user_set is None or s.user in user_set)
    ]
