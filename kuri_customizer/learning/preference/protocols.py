"""What the app reads from the learning layer's suggester, as a structural type.

:class:`~kuri_customizer.learning.preference.suggest.Suggester` satisfies :class:`SuggesterSurface`; the
app's test fakes satisfy it or the part their code under test calls (they are cast where they
leave some of it out, and the app's ``hasattr`` checks say what it does without that part).
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Protocol

import numpy as np

from kuri_customizer.names import BehaviorRef, Modality, Signal

if TYPE_CHECKING:
    from kuri_customizer.learning.preference.suggest import SignalSuggestion, Suggestion


class Ordering(Protocol):
    """The whole modality's ordering (the Explore list with an empty query)."""

    def top(self, signal: Signal, modality: Modality, n: int) -> list[BehaviorRef]:
        """The ``n`` best behaviors of the modality."""
        ...


class SuggesterSurface(Ordering, Protocol):
    """One user's suggestions, quick choices and rankings for every (signal, modality)."""

    def batch(self) -> AbstractContextManager[None]:
        """One page action: its updates may leave resample-moves for :meth:`settle`."""
        ...

    def pending(self) -> bool:
        """Whether a finished batch left resample-moves."""
        ...

    def settle(self) -> int:
        """Run them (the app: in the background, after the action)."""
        ...

    def prepare(self, signal: Signal, modality: Modality) -> None:
        """Compute or load the features of (signal, modality) (slow the first time)."""
        ...

    def sync(self, signal: Signal, modality: Modality) -> int:
        """Apply the events logged since the last call; how many pieces of evidence."""
        ...

    def n_evidence(self, signal: Signal, modality: Modality) -> int:
        """How many answers/rankings (and weighted tries) the posterior holds."""
        ...

    def order(
        self, signal: Signal, modality: Modality, refs: Sequence[BehaviorRef]
    ) -> list[BehaviorRef]:
        """``refs`` best first."""
        ...

    def next_query(self, signal: Signal, modality: Modality, *, k: int = 3) -> list[BehaviorRef]:
        """The ``k`` options of the next quick choice."""
        ...

    def ranking(
        self, signal: Signal, modality: Modality
    ) -> tuple[list[BehaviorRef], np.ndarray, np.ndarray, str]:
        """(refs, scores, allowed, basis) of the whole modality."""
        ...

    def suggest(
        self, signal: Signal, modality: Modality, *, top: int = 5, diversity: float = 0.3
    ) -> Sequence[Suggestion]:
        """The ``top`` suggestions, diverse and explained."""
        ...

    def suggest_signal(self, signal: Signal) -> SignalSuggestion:
        """Whole-signal suggestions: the best per modality, triples, other users' finals."""
        ...
