"""Plain data the store returns: users, presented sets, answers, rankings, finalizations.

These are event rows as logged (row ids, times, the order shown). The learning layer's views of
the same events have their own names: :class:`kuri_customizer.learning.study.ExplorationSet`
(explored/ignored split), :class:`kuri_customizer.learning.study.StudyQueryAnswer` (study ids)
and the feature-space evidence of :mod:`kuri_customizer.learning.preference.rewards` (``ChoiceEvidence``,
``RankingEvidence``...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from kuri_customizer.names import BehaviorRef, Modality, Signal

CONTEXTS: tuple[str, ...] = ("search", "query", "ranking", "suggestions")
"""Where a presented set was shown: the search list, a 3-option query, a ranking, suggestions."""


@dataclass(frozen=True)
class User:
    """One user profile."""

    id: int
    """Row id (stable for the life of the database)."""
    name: str
    """Unique display name."""
    created: float
    """Unix time the profile was created."""


@dataclass(frozen=True)
class PresentedSet:
    """The options one page showed together, and which of them the user tried."""

    id: int
    """Row id of the presented set."""
    user: str
    """User name."""
    signal: Signal
    """Signal being designed."""
    modality: Modality
    """Modality of every shown option."""
    context: str
    """One of :data:`CONTEXTS`."""
    time: float
    """Unix time the set was shown."""
    shown: tuple[BehaviorRef, ...]
    """Every option, in display order."""
    explored: tuple[BehaviorRef, ...]
    """Options tried at least once, in order of the first try."""
    ignored: tuple[BehaviorRef, ...]
    """Options shown and never tried, in display order."""
    tries: tuple[tuple[BehaviorRef, float], ...] = ()
    """Every try (ref, unix time) in time order, repeats included."""
    session_id: int | None = None
    """Session the set belongs to, when the caller gave one."""
    search_id: int | None = None
    """The search that produced the list, when the caller gave one."""


@dataclass(frozen=True)
class QueryAnswer:
    """A quick choice: three (or more) options and the chosen one, or none of them."""

    id: int
    """Row id."""
    user: str
    """User name."""
    signal: Signal
    """Signal being designed."""
    modality: Modality
    """Modality of the options."""
    time: float
    """Unix time of the answer."""
    options: tuple[BehaviorRef, ...]
    """The options in display order."""
    choice: BehaviorRef | None
    """The chosen option, or None for "none of these"."""
    presented_id: int | None = None
    """The presented set logged for the same options, when the caller gave one."""
    session_id: int | None = None
    """Session, when given."""


@dataclass(frozen=True)
class Ranking:
    """Options ordered from worst to best."""

    id: int
    """Row id."""
    user: str
    """User name."""
    signal: Signal
    """Signal being designed."""
    modality: Modality
    """Modality of the options."""
    time: float
    """Unix time of the ranking."""
    worst_to_best: tuple[BehaviorRef, ...]
    """Index 0 is the least preferred, the last one the most preferred."""
    trial: int | None = None
    """Trial number in a ranking study, when given."""
    conditions: tuple[str | None, ...] = ()
    """Per item (same order as ``worst_to_best``) the condition that produced it, or None."""
    session_id: int | None = None
    """Session, when given."""


@dataclass(frozen=True)
class Finalization:
    """One finalization: the chosen behavior (or none) of one modality of one signal."""

    id: int
    """Row id; the latest per (user, signal, modality) is current."""
    user: str
    """User name."""
    signal: Signal
    """The signal."""
    modality: Modality
    """The modality."""
    time: float
    """Unix time."""
    ref: BehaviorRef | None
    """The chosen behavior, or None when the modality is left out."""
    session_id: int | None = None
    """Session, when given."""


@dataclass(frozen=True)
class Event:
    """Any logged event, for a time-ordered view of a user's history."""

    kind: str
    """``search``, ``presented``, ``try``, ``query_answer``, ``ranking`` or ``finalize``."""
    id: int
    """Row id in the event's own table."""
    user: str
    """User name."""
    time: float
    """Unix time."""
    signal: Signal | None
    """Signal, when the event has one."""
    modality: Modality | None
    """Modality, when the event has one."""
    data: dict[str, Any] = field(default_factory=dict)
    """Kind-specific fields (query text, refs as strings, choice...)."""


UserLike = str | User
"""A user given by name or as a :class:`User`."""
