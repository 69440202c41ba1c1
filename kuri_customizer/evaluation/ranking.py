"""Study 2's ranking participants, their 100 ordered pairs, and leak-free train/test splits.

    parts = load_rankings(Path("../shared/clea-study"))           # 42 participants
    pairs = participant_pairs(parts[0])                           # (100, 2): [loser, winner]
    split = split_pairs(pairs, rng=np.random.default_rng(0))       # 70 train / 30 test

File format (``ranking/results/{pid}{signal}.csv``, CRLF): ``condition, rank, signal, trial,
modality, id, pid, name, time``; 50 rows (10 trials × 5); ``rank`` 4 = most preferred. Trials
4 and 9 re-rank earlier winners ("super rankings"); the favorite is the rank-4 item of trial 9.
``0idle.csv`` is a pilot with 7 columns and all three modalities: it is skipped.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.learning.study import N_TRIALS, PER_TRIAL
from kuri_customizer.names import Modality, Signal, parse_modality, parse_signal

RESULTS_DIR = Path("ranking") / "results"
PILOT_FILES = frozenset({"0idle.csv"})
REQUIRED = ("condition", "rank", "signal", "trial", "modality", "id", "pid")


@dataclass(frozen=True)
class RankingParticipant:
    """One study-2 participant: one signal, one modality, 10 rankings of 5."""

    pid: int
    """Participant id (study 2: 1-42)."""
    signal: Signal
    """The signal they ranked for."""
    modality: Modality
    """The modality of every item."""
    trials: tuple[tuple[int, ...], ...]
    """Per trial, behavior ids worst to best (10 × 5)."""
    conditions: tuple[tuple[str, ...], ...] = ()
    """The feature method that produced each item, aligned with ``trials`` (unreliable on
    trials 4 and 9)."""
    source: str = ""
    """The file it came from."""

    @property
    def favorite(self) -> int:
        """The overall favorite: the best item of the last trial."""
        return self.trials[-1][-1]

    @property
    def items(self) -> tuple[int, ...]:
        """Every distinct behavior id ranked, in first-appearance order."""
        return tuple(dict.fromkeys(i for t in self.trials for i in t))


def _parse_file(path: Path) -> RankingParticipant:
    with path.open(newline="", encoding="utf-8") as fh:  # csv handles CRLF
        reader = csv.DictReader(fh)
        missing = [c for c in REQUIRED if c not in (reader.fieldnames or [])]
        if missing:
            raise ValidationError(f"{path}: missing column(s) {', '.join(missing)}")
        rows = list(reader)
    by_trial: dict[int, list[tuple[int, int, str]]] = {}
    pids, signals, modalities = set(), set(), set()
    for n, row in enumerate(rows, start=2):
        try:
            trial, rank, ident = int(row["trial"]), int(row["rank"]), int(row["id"])
            pids.add(int(row["pid"]))
        except ValueError:
            raise ValidationError(
                f"{path} line {n}: trial, rank, id and pid must be integers"
            ) from None
        if not (0 <= trial < N_TRIALS and 0 <= rank < PER_TRIAL):
            raise ValidationError(f"{path} line {n}: expected trial 0-9 and rank 0-4")
        signals.add(parse_signal(row["signal"], field=f"{path} line {n}: signal"))
        modalities.add(parse_modality(row["modality"], field=f"{path} line {n}: modality"))
        by_trial.setdefault(trial, []).append((rank, ident, row["condition"]))
    if len(pids) != 1 or len(signals) != 1 or len(modalities) != 1:
        raise ValidationError(f"{path}: expected one pid, one signal and one modality")
    if sorted(by_trial) != list(range(N_TRIALS)):
        raise ValidationError(f"{path}: expected trials 0-9, found {sorted(by_trial)}")
    trials, conds = [], []
    for t in range(N_TRIALS):
        ranked = sorted(by_trial[t])
        if [r for r, _, _ in ranked] != list(range(PER_TRIAL)):
            raise ValidationError(f"{path}: trial {t} must rank 5 items 0-4 once each")
        trials.append(tuple(i for _, i, _ in ranked))
        conds.append(tuple(c for _, _, c in ranked))
    return RankingParticipant(
        pid=pids.pop(),
        signal=signals.pop(),
        modality=modalities.pop(),
        trials=tuple(trials),
        conditions=tuple(conds),
        source=str(path),
    )


def load_rankings(study_dir: Path, *, modality: Modality | None = None) -> list[RankingParticipant]:
    """Load every ranking participant (the study: 42, 14 per modality), sorted by pid.

    Raises:
        NotFoundError: no ``ranking/results`` folder.
        ValidationError: a malformed file (named).
    """
    folder = Path(study_dir) / RESULTS_DIR
    if not folder.is_dir():
        raise NotFoundError(f"{folder}: ranking results not found; pass --study DIR")
    out = []
    for path in sorted(folder.glob("*.csv")):
        if path.name in PILOT_FILES or not re.match(r"^\d+", path.name):
            continue
        part = _parse_file(path)
        if modality is None or part.modality is modality:
            out.append(part)
    return sorted(out, key=lambda p: p.pid)


def trial_pairs(worst_to_best: Sequence[int]) -> np.ndarray:
    """The 10 ordered pairs of one 5-item ranking: rows [loser, winner]; shape (10, 2)."""
    items = list(worst_to_best)
    return np.array(
        [[items[i], items[j]] for i in range(len(items)) for j in range(i + 1, len(items))],
        dtype=np.int64,
    ).reshape(-1, 2)


def participant_pairs(part: RankingParticipant | Sequence[Sequence[int]]) -> np.ndarray:
    """All ordered pairs of a participant (10 trials → 100), rows [loser, winner], trial order."""
    trials = part.trials if isinstance(part, RankingParticipant) else part
    return np.concatenate([trial_pairs(t) for t in trials], axis=0)


@dataclass(frozen=True)
class PairSplit:
    """A train/test split of one participant's pairs (indices into the pair array)."""

    train: np.ndarray
    """Row indices of the training pairs, shape (n_train,)."""
    test: np.ndarray
    """Row indices of the held-out pairs, shape (n_test,); disjoint from ``train``."""


def split_pairs(
    pairs: np.ndarray, *, rng: np.random.Generator, train_fraction: float = 0.7
) -> PairSplit:
    """Shuffle the pairs and cut them 70 / 30 (the authors' protocol; 100 pairs → 70 / 30).

    The split is over pair *rows*: a held-out row is never in training. (A repeated comparison
    — the super rankings re-rank earlier items — may occur in both halves, as in the paper.)
    """
    n = len(pairs)
    if n < 2:
        raise ValidationError(f"split_pairs: need at least 2 pairs, got {n}")
    if not 0.0 < train_fraction < 1.0:
        raise ValidationError("split_pairs: train_fraction must be in (0, 1)")
    order = rng.permutation(n)
    cut = int(round(train_fraction * n))
    cut = min(max(cut, 1), n - 1)
    return PairSplit(train=np.sort(order[:cut]), test=np.sort(order[cut:]))
