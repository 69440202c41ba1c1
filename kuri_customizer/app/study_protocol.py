"""Study 2's ranking protocol for one's own participants (docs/evaluation.md, "Populations").

A participant ranks 10 trials of 5 behaviors of one signal and modality. Items of the regular
trials are nearest neighbours of the designers' final signals (the exemplars) under each
feature method; the method that produced an item is logged as its condition. Trials 4 and 9
(0-based) are "super rankings": trial 4 re-ranks the winners of trials 0–3 plus the runner-up
of trial 3; trial 9 re-ranks the winners of trials 5–8 plus the winner of trial 4, so the best
item of trial 9 is the participant's overall favorite.

    trials = plan_ranking_study({"random": [...], "tags": [...]}, rng=np.random.default_rng(0))
    items = super_trial_items(answers, 4)   # filled at run time from the earlier answers
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.learning.features.tagfeatures import tag_features
from kuri_customizer.learning.study import (
    DEFAULT_COLLECTIONS,
    N_TRIALS,
    PER_TRIAL,
    SUPER_TRIALS,
    load_final_signals,
)
from kuri_customizer.names import BehaviorRef, Modality, Signal, parse_modality, parse_signal

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


@dataclass(frozen=True)
class Trial:
    """One planned trial: its items in display order and the method that produced each."""

    index: int
    """0-based trial number."""
    refs: tuple[BehaviorRef, ...]
    """Items in display order (empty for a super trial until :func:`super_trial_items`)."""
    conditions: tuple[str, ...]
    """Method name per item (same length as ``refs``)."""
    is_super: bool = False
    """A super ranking, filled from earlier answers."""


Answer = tuple[Sequence[BehaviorRef], Sequence[str | None]]
"""One answered trial: (items worst → best, condition per item in that order)."""


def _super_sources(trial_index: int, *, n_trials: int) -> list[int]:
    supers = [t for t in SUPER_TRIALS if t < n_trials]
    if trial_index not in supers:
        raise ValidationError(f"trial: {trial_index} is not a super trial (those are {supers})")
    prev = max((t for t in supers if t < trial_index), default=-1)
    return list(range(prev + 1, trial_index))


def plan_ranking_study(
    candidates_by_method: Mapping[str, Sequence[BehaviorRef]],
    *,
    rng: np.random.Generator,
    n_trials: int = N_TRIALS,
    per_trial: int = PER_TRIAL,
) -> list[Trial]:
    """Plan the trials of one participant.

    Each regular trial takes ``per_trial`` items; item slots go to the methods in a shuffled
    round robin, each method giving its next unused candidate (nearest first); no item appears
    in two regular trials. A method that runs out leaves its slot to the others.

    Args:
        candidates_by_method: per method, its candidate refs, best (nearest) first.
        rng: shuffles the method order and each trial's display order.
        n_trials: trials in all (super trials at 4 and 9 when within range).
        per_trial: items per trial.

    Returns:
        ``n_trials`` trials; super trials have no items yet.

    Raises:
        KuriError: no methods, or too few distinct candidates for the regular trials.
    """
    methods = [m for m in candidates_by_method]
    if not methods:
        raise ValidationError("candidates_by_method: expected at least one method")
    if per_trial < 2 or n_trials < 1:
        raise ValidationError("plan: expected per_trial >= 2 and n_trials >= 1")
    pos = {m: 0 for m in methods}
    used: set[BehaviorRef] = set()

    def take(method: str) -> BehaviorRef | None:
        cands = candidates_by_method[method]
        while pos[method] < len(cands):
            ref = cands[pos[method]]
            pos[method] += 1
            if ref not in used:
                used.add(ref)
                return ref
        return None

    order = [methods[i] for i in rng.permutation(len(methods))]
    slot = 0
    trials: list[Trial] = []
    for t in range(n_trials):
        if t in SUPER_TRIALS:
            trials.append(Trial(t, (), (), is_super=True))
            continue
        items: list[tuple[BehaviorRef, str]] = []
        tried = 0
        while len(items) < per_trial and tried < len(order):
            method = order[slot % len(order)]
            slot += 1
            ref = take(method)
            if ref is None:
                tried += 1
                continue
            tried = 0
            items.append((ref, method))
        if len(items) < per_trial:
            raise KuriError(
                f"plan: too few distinct candidates for trial {t} "
                f"(need {per_trial} per trial from {', '.join(methods)})"
            )
        shown = [items[i] for i in rng.permutation(per_trial)]
        trials.append(Trial(t, tuple(r for r, _ in shown), tuple(c for _, c in shown)))
    return trials


def super_trial_items(
    answers: Mapping[int, Answer], trial_index: int, *, per_trial: int = PER_TRIAL
) -> list[tuple[BehaviorRef, str | None]]:
    """The items of super trial ``trial_index`` from the earlier answers.

    Trial 4: the winners (best items) of trials 0–3, then runner-ups from trial 3 backwards
    until ``per_trial``. Trial 9: the winners of trials 5–8, then the winner of trial 4, then
    runner-ups. Each item keeps the condition it had when first ranked.

    Args:
        answers: per answered trial index, (items worst → best, conditions in that order).
        trial_index: 4 or 9.
        per_trial: items wanted.

    Returns:
        ``(ref, condition)`` pairs, at most ``per_trial``, without repeats.

    Raises:
        ValidationError: not a super trial, or an earlier trial is not answered yet.
    """
    sources = _super_sources(trial_index, n_trials=max(SUPER_TRIALS) + 1)
    missing = [t for t in sources if t not in answers]
    if missing:
        raise ValidationError(f"trial {trial_index}: trials {missing} are not answered yet")
    out: list[tuple[BehaviorRef, str | None]] = []

    def add(trial: int, rank_from_best: int) -> None:
        refs, conds = answers[trial]
        if rank_from_best < len(refs):
            ref = refs[len(refs) - 1 - rank_from_best]
            cond = list(conds)[len(refs) - 1 - rank_from_best] if conds else None
            if ref not in [r for r, _ in out] and len(out) < per_trial:
                out.append((ref, cond))

    for t in sources:
        add(t, 0)
    for t in (x for x in SUPER_TRIALS if x < trial_index and x in answers):
        add(t, 0)
    for depth in range(1, per_trial):
        for t in reversed(sources):
            add(t, depth)
    return out


def nearest_to_exemplars(
    features: np.ndarray, exemplar_indices: Sequence[int], k: int
) -> np.ndarray:
    """The ``k`` rows nearest (cosine) to the exemplars, excluding the exemplars themselves.

    Rows are taken round robin: every exemplar's nearest, then every exemplar's second
    nearest, and so on, skipping repeats.

    Args:
        features: (N, d) features.
        exemplar_indices: rows of the exemplars.
        k: how many to return (fewer when N is smaller).

    Returns:
        (≤k,) int64 row indices, nearest first.

    Raises:
        ValidationError: no exemplars, or an index out of range.
    """
    feats = np.asarray(features, dtype=np.float64)
    ex = [int(i) for i in exemplar_indices]
    if feats.ndim != 2:
        raise ValidationError(f"features: expected shape (N, d), got {feats.shape}")
    if not ex or any(not 0 <= i < len(feats) for i in ex):
        raise ValidationError(f"exemplar_indices: expected 1+ rows in 0..{len(feats) - 1}")
    norms = np.linalg.norm(feats, axis=1, keepdims=True)
    unit = feats / np.where(norms > 0, norms, 1.0)
    sims = unit[ex] @ unit.T  # (E, N)
    sims[:, ex] = -np.inf
    ranked = np.argsort(-sims, axis=1, kind="stable")
    exclude = set(ex)
    out: list[int] = []
    seen: set[int] = set()
    for col in range(ranked.shape[1]):
        for row in range(ranked.shape[0]):
            j = int(ranked[row, col])
            if j not in seen and j not in exclude:
                seen.add(j)
                out.append(j)
                if len(out) >= k:
                    return np.asarray(out, dtype=np.int64)
    return np.asarray(out, dtype=np.int64)


def _library_refs(lib: LibraryReader, modality: Modality) -> list[BehaviorRef]:
    return list(lib.refs(modality))


def study_exemplars(
    study_dir: Path, signal: Signal | str, modality: Modality | str
) -> list[BehaviorRef]:
    """The designers' final choices of (signal, modality) as library refs.

    Kinetic study ids are the built-in kinetic ids; visual and auditory ones live in the
    ``study`` collection the user imported.
    """
    sig, m = parse_signal(signal), parse_modality(modality)
    coll = DEFAULT_COLLECTIONS[m]
    ids = sorted({i for f in load_final_signals(Path(study_dir)) if f.signal is sig
                  for i in [f.get(m)] if i is not None})  # fmt: skip
    return [BehaviorRef(coll, m, i) for i in ids]


def ranking_candidates(
    lib: LibraryReader,
    exemplars: Sequence[BehaviorRef],
    modality: Modality | str,
    *,
    rng: np.random.Generator,
    k: int = 60,
    data_dir: Path | None = None,
) -> dict[str, list[BehaviorRef]]:
    """Candidate items per method: ``random``, ``tags`` and (when a model exists) ``learned``.

    Args:
        lib: the open library (``refs``/``search`` and ``get``).
        exemplars: the designers' final choices (see :func:`study_exemplars`).
        modality: which modality.
        rng: draws the ``random`` candidates.
        k: candidates per method.
        data_dir: where trained models live; ``learned`` is added when one is found there.

    Returns:
        Per method, refs nearest first.

    Raises:
        KuriError: no exemplar is in the library (visual/auditory need the ``study``
            collection imported).
    """
    m = parse_modality(modality)
    refs = _library_refs(lib, m)
    row = {r: i for i, r in enumerate(refs)}
    ex = [row[r] for r in exemplars if r in row]
    if not ex:
        where = (
            "the built-in kinetic library"
            if m is Modality.KINETIC
            else (
                "the library; import the study's assets as collection 'study' with their study ids"
            )
        )
        raise KuriError(f"{m.value}: none of the designers' final choices is in {where}")
    others = np.asarray([i for i in range(len(refs)) if i not in set(ex)], dtype=np.int64)
    out: dict[str, list[BehaviorRef]] = {
        "random": [refs[int(i)] for i in rng.permutation(others)[:k]]
    }
    feats, _ = tag_features([tuple(lib.get(r).tags) for r in refs], min_count=1)
    out["tags"] = [refs[int(i)] for i in nearest_to_exemplars(feats, ex, k)]
    if data_dir is not None:
        learned = _learned(Path(data_dir), lib, m, refs)
        if learned is not None:
            out["learned"] = [refs[int(i)] for i in nearest_to_exemplars(learned, ex, k)]
    return out


def _learned(
    data_dir: Path, lib: LibraryReader, m: Modality, refs: list[BehaviorRef]
) -> np.ndarray | None:
    try:
        from kuri_customizer.learning.features.embeddings import library_embeddings
        from kuri_customizer.learning.features.models import find_current

        if find_current(data_dir, scope="population", modality=m, signal=None) is None:
            return None
        got, feats = library_embeddings(data_dir, lib, m)
    except (KuriError, ImportError, AttributeError, TypeError):
        return None
    index = {r: i for i, r in enumerate(got)}
    if any(r not in index for r in refs):
        return None
    return np.asarray(feats)[[index[r] for r in refs]]
