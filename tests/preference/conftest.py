"""Helpers for the preference tests: a simulated user and an in-memory store."""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pytest

from kuri_customizer.errors import NotFoundError
from kuri_customizer.learning.preference.rewards.evidence import ChoiceEvidence
from kuri_customizer.names import BehaviorRef, Modality, Signal, parse_modality, parse_signal
from kuri_customizer.store.protocols import EventReads, RefLike
from kuri_customizer.store.records import PresentedSet, QueryAnswer, Ranking, User, UserLike


def simulate_choices(
    features: np.ndarray,
    w_true: np.ndarray,
    n: int,
    rng: np.random.Generator,
    *,
    beta: float | None = None,
) -> list[ChoiceEvidence]:
    """n random 3-option queries answered by a noiseless (beta None) or Boltzmann user."""
    out = []
    for _ in range(n):
        idx = rng.choice(features.shape[0], 3, replace=False)
        r = features[idx] @ w_true
        r = np.append(r, -r.mean())
        if beta is None:
            c = int(np.argmax(r))
        else:
            p = np.exp(beta * (r - r.max()))
            c = int(rng.choice(4, p=p / p.sum()))
        out.append(ChoiceEvidence(features[idx], None if c == 3 else c))
    return out


class UnitFeatures(Protocol):
    """``make(n, d, seed) -> (features (n, d) with unit rows, unit w_true (d,))``."""

    def __call__(self, n: int, d: int, seed: int) -> tuple[np.ndarray, np.ndarray]: ...


@pytest.fixture
def unit_features() -> UnitFeatures:
    def make(n: int, d: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        f = rng.standard_normal((n, d))
        f /= np.linalg.norm(f, axis=1, keepdims=True)
        w = rng.standard_normal(d)
        return f, w / np.linalg.norm(w)

    return make


@dataclass
class FakeStore(EventReads):
    """The read side of kuri_customizer.store.Store, in memory (for fast tests), plus the
    writes the simulated users make."""

    users: list[str] = field(default_factory=list)
    answers: list[QueryAnswer] = field(default_factory=list)
    ranks: list[Ranking] = field(default_factory=list)
    sets: list[PresentedSet] = field(default_factory=list)
    finals: dict[str, dict[Signal, dict[Modality, BehaviorRef | None]]] = field(
        default_factory=dict
    )
    _ids: itertools.count = field(default_factory=lambda: itertools.count(1))

    def _check(self, user: str) -> None:
        if user not in self.users:
            raise NotFoundError(f"user: no user named {user!r}")

    def list_users(self) -> list[User]:
        return [User(i + 1, u, 0.0) for i, u in enumerate(self.users)]

    def log_query_answer(
        self,
        user: str,
        signal: Signal | str,
        modality: Modality | str,
        options: Sequence[RefLike],
        choice: RefLike | None,
    ) -> int:
        self._check(user)
        i = next(self._ids)
        opts = tuple(BehaviorRef.parse(o) for o in options)
        ch = None if choice is None else BehaviorRef.parse(choice)
        self.answers.append(
            QueryAnswer(
                i, user, parse_signal(signal), parse_modality(modality), time.time(), opts, ch
            )
        )
        return i

    def log_ranking(
        self,
        user: str,
        signal: Signal | str,
        modality: Modality | str,
        worst_to_best: Sequence[RefLike],
    ) -> int:
        self._check(user)
        i = next(self._ids)
        refs = tuple(BehaviorRef.parse(o) for o in worst_to_best)
        self.ranks.append(
            Ranking(i, user, parse_signal(signal), parse_modality(modality), time.time(), refs)
        )
        return i

    def finalize(
        self, user: str, signal: Signal | str, modality: Modality | str, ref: RefLike | None
    ) -> None:
        self._check(user)
        self.finals.setdefault(user, {}).setdefault(parse_signal(signal), {})[
            parse_modality(modality)
        ] = None if ref is None else BehaviorRef.parse(ref)

    def final_signals(self, user: UserLike) -> dict[Signal, dict[Modality, BehaviorRef | None]]:
        name = user if isinstance(user, str) else user.name
        self._check(name)
        return self.finals.get(name, {})

    def _match(
        self,
        rec: QueryAnswer | Ranking | PresentedSet,
        user: UserLike | None,
        signal: Signal | str | None,
        modality: Modality | str | None,
    ) -> bool:
        return (
            (user is None or rec.user == user)
            and (signal is None or rec.signal is parse_signal(signal))
            and (modality is None or rec.modality is parse_modality(modality))
        )

    def query_answers(
        self,
        *,
        user: UserLike | None = None,
        signal: Signal | str | None = None,
        modality: Modality | str | None = None,
    ) -> list[QueryAnswer]:
        return [a for a in self.answers if self._match(a, user, signal, modality)]

    def rankings(
        self,
        *,
        user: UserLike | None = None,
        signal: Signal | str | None = None,
        modality: Modality | str | None = None,
    ) -> list[Ranking]:
        return [a for a in self.ranks if self._match(a, user, signal, modality)]

    def presented_sets(
        self,
        *,
        user: UserLike | None = None,
        signal: Signal | str | None = None,
        modality: Modality | str | None = None,
        context: str | None = None,
    ) -> list[PresentedSet]:
        return [a for a in self.sets if self._match(a, user, signal, modality)]


@pytest.fixture
def fake_store() -> FakeStore:
    return FakeStore()
