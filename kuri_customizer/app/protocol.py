"""``launch --protocol ranking``: the Rank panel runs study 2's protocol for a researcher.

A :class:`RankingProtocol` plans each participant's 10 trials (seeded by the user, signal and
modality, so a restarted server plans the same) and tells the Rank panel the next five
options. Progress is the store itself: the rankings this user already logged for the
protocol's signal and modality with a trial number say which trial is next.
"""

from __future__ import annotations

import threading
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.app.study_protocol import (
    N_TRIALS,
    PER_TRIAL,
    Answer,
    Trial,
    plan_ranking_study,
    ranking_candidates,
    study_exemplars,
    super_trial_items,
)
from kuri_customizer.errors import ValidationError
from kuri_customizer.names import BehaviorRef, Modality, Signal, parse_modality, parse_signal

if TYPE_CHECKING:
    from kuri_customizer.store.protocols import EventReads


@dataclass
class RankingProtocol:
    """The planned study for one (signal, modality).

    Args:
        signal: the signal every trial is about.
        modality: the modality ranked.
        candidates: per method, candidate refs nearest first (see ``ranking_candidates``),
            or a function computing them on first use (the library opens in the background).
    """

    signal: Signal
    modality: Modality
    candidates: (
        Mapping[str, Sequence[BehaviorRef]] | Callable[[], Mapping[str, Sequence[BehaviorRef]]]
    )
    n_trials: int = N_TRIALS
    _plans: dict[str, list[Trial]] = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def method_candidates(self) -> Mapping[str, Sequence[BehaviorRef]]:
        """The candidates per method (computed once when given as a function)."""
        with self._lock:
            if callable(self.candidates):
                self.candidates = self.candidates()
            return self.candidates

    @classmethod
    def from_study(
        cls, library: Callable[[], Any], study_dir: Path, *, signal: Signal | str,
        modality: Modality | str, data_dir: Path | None = None, seed: int = 0,
    ) -> RankingProtocol:  # fmt: skip
        """A protocol whose candidates come from the designers' final signals in ``study_dir``.

        The study file is read now (KuriError when missing or malformed); the candidates are
        computed on first use from ``library()`` (KuriError when no exemplar is in it).
        """
        sig, m = parse_signal(signal), parse_modality(modality)
        ex = study_exemplars(Path(study_dir), sig, m)
        if not ex:
            raise ValidationError(
                f"--study: final_signals.csv has no {m.value} choice for {sig.value}"
            )

        def load() -> Mapping[str, Sequence[BehaviorRef]]:
            rng = np.random.default_rng(seed)
            return ranking_candidates(library(), ex, m, rng=rng, data_dir=data_dir)

        return cls(sig, m, load)

    def plan(self, user: str) -> list[Trial]:
        """The user's trials (the same on every call and every restart)."""
        if user not in self._plans:
            key = f"{user}|{self.signal.value}|{self.modality.value}"
            rng = np.random.default_rng(zlib.crc32(key.encode()))
            cands = self.method_candidates()
            self._plans[user] = plan_ranking_study(cands, rng=rng, n_trials=self.n_trials)
        return self._plans[user]

    def answers(self, store: EventReads, user: str) -> dict[int, Answer]:
        """Trials the user already ranked (trial → (worst → best, conditions))."""
        out: dict[int, Answer] = {}
        for r in store.rankings(user=user, signal=self.signal, modality=self.modality):
            if r.trial is not None and 0 <= r.trial < self.n_trials:
                out[int(r.trial)] = (list(r.worst_to_best), list(r.conditions))
        return out

    def next_trial(self, store: EventReads, user: str) -> int | None:
        """The first trial not ranked yet, or None when the session is complete."""
        done = self.answers(store, user)
        return next((t for t in range(self.n_trials) if t not in done), None)

    def items(
        self, store: EventReads, user: str
    ) -> tuple[int, list[tuple[BehaviorRef, str | None]]]:
        """The next trial's number and its (ref, condition) items in display order.

        Raises:
            ValidationError: when all trials are done.
        """
        trial = self.next_trial(store, user)
        if trial is None:
            raise ValidationError(f"rank: the session is complete ({self.n_trials} trials)")
        planned = self.plan(user)[trial]
        if planned.is_super:
            return trial, super_trial_items(self.answers(store, user), trial, per_trial=PER_TRIAL)
        return trial, list(zip(planned.refs, planned.conditions, strict=True))
