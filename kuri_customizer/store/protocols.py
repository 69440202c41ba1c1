"""The store as the other layers see it, as structural types.

:class:`EventReads` is what the learning layer reads (the methods of
:class:`~kuri_customizer.store.queries.StoreReads` it uses, plus the user list);
:class:`EventLog` adds the writes the app and the simulated study users make.
:class:`~kuri_customizer.store.Store` satisfies both; the tests' in-memory stores satisfy
:class:`EventReads`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.store.records import PresentedSet, QueryAnswer, Ranking, User, UserLike
from kuri_customizer.store.store import RefLike


class EventReads(Protocol):
    """The events one user's preference model is built from."""

    def list_users(self) -> list[User]:
        """Every user."""
        ...

    def final_signals(self, user: UserLike) -> dict[Signal, dict[Modality, BehaviorRef | None]]:
        """The current choice per signal and modality (unset pairs absent)."""
        ...

    def presented_sets(
        self,
        *,
        user: UserLike | None = None,
        signal: str | Signal | None = None,
        modality: str | Modality | None = None,
        context: str | None = None,
    ) -> list[PresentedSet]:
        """Presented sets with their explored / ignored split, oldest first."""
        ...

    def query_answers(
        self,
        *,
        user: UserLike | None = None,
        signal: str | Signal | None = None,
        modality: str | Modality | None = None,
    ) -> list[QueryAnswer]:
        """Quick-choice answers, oldest first."""
        ...

    def rankings(
        self,
        *,
        user: UserLike | None = None,
        signal: str | Signal | None = None,
        modality: str | Modality | None = None,
    ) -> list[Ranking]:
        """Rankings, oldest first."""
        ...


class EventLog(EventReads, Protocol):
    """The reads plus every write the app makes: profiles, sessions, page state and the
    events of one page (each method commits before it returns)."""

    def user(self, name: UserLike, *, create: bool = True) -> User:
        """The user called ``name`` (created when missing and ``create``)."""
        ...

    def last_user(self) -> str | None:
        """The profile opened last."""
        ...

    def ui_state(self, user: UserLike) -> dict:
        """Where ``user`` was on the page."""
        ...

    def set_ui_state(self, user: UserLike, state: dict) -> None:
        """Remember where ``user`` is on the page."""
        ...

    def start_session(self, user: UserLike, *, client: str | None = None) -> int:
        """Open a session; returns its id."""
        ...

    def end_session(self, session_id: int) -> None:
        """Close a session."""
        ...

    def log_search(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        query: str,
        tags: Sequence[str] = (),
        *,
        session: int | None = None,
    ) -> int:
        """Log a search; returns its id."""
        ...

    def log_presented(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        refs: Sequence[RefLike],
        *,
        context: str,
        search_id: int | None = None,
        session: int | None = None,
    ) -> int:
        """Log the options shown together; returns the set id."""
        ...

    def log_try(self, user: UserLike, presented_id: int, ref: RefLike) -> int:
        """Log a try of one shown option; returns its id."""
        ...

    def log_query_answer(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        options: Sequence[RefLike],
        choice: RefLike | None,
        *,
        presented_id: int | None = None,
        session: int | None = None,
    ) -> int:
        """Log a quick-choice answer (``choice`` None = none of these); returns its id."""
        ...

    def log_ranking(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        worst_to_best: Sequence[RefLike],
        *,
        trial: int | None = None,
        conditions: Sequence[str | None] | None = None,
        session: int | None = None,
    ) -> int:
        """Log a ranking, least preferred first; returns its id."""
        ...

    def finalize(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        ref_or_none: RefLike | None,
        *,
        session: int | None = None,
    ) -> int:
        """Make ``ref_or_none`` the current choice of one modality of one signal."""
        ...

    def finalize_many(
        self,
        user: UserLike,
        choices: dict[Signal, dict[Modality, BehaviorRef | None]],
        *,
        session: int | None = None,
    ) -> list[int]:
        """Finalize several pairs in one transaction."""
        ...

    def undo_last(
        self, user: UserLike, signal: str | Signal
    ) -> tuple[str, Modality, BehaviorRef | None] | None:
        """Take back the newest kept choice or quick-choice answer of ``signal``."""
        ...
