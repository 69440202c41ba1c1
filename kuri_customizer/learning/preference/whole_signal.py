"""Whole-signal suggestions: a visual + auditory + kinetic triple for one signal (pure).

Each part comes from its modality's best candidates; a triple's score is the sum of its parts'
standardized ranking scores plus ``bonus`` for every pair of its parts that another user
finalized together for the signal (so a combination people settled on rises).

The few triples shown are different signals, not one signal in variants: no two shown triples
share a part, and no two parts of one modality across them are near-duplicates
(:func:`near_duplicates`: the rule of :func:`kuri_customizer.learning.preference.diversity.diverse_top`,
variants of one recipe that differ only in easing, palette, timbre or tempo, or feature cosine
≥ .95). When the candidates cannot give ``top`` such triples (a modality with fewer distinct
parts than ``top``), the rest are filled with triples that share no part but may hold
near-duplicates, and only then with triples that do not repeat all but one part of a shown one
(the rule before; with three modalities: at most one part in common).

:func:`explain_triple` says why a triple is suggested (its parts' own reasons, and which other
users finalized which of its parts together); the wording is
:meth:`kuri_customizer.learning.preference.explain.SignalExplanation.render`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from kuri_customizer.learning.preference.explain import Explanation, PartReason, SignalExplanation
from kuri_customizer.names import MODALITIES, BehaviorRef, Modality

Scores = dict[Modality, tuple[dict[BehaviorRef, int], np.ndarray]]
"""Per modality: (ref → row, standardized scores (N,))."""
Near = Callable[[BehaviorRef, BehaviorRef], bool]
"""Whether two behaviors of one modality are near-duplicates."""
Finals = Sequence[tuple[str, Mapping[Modality, BehaviorRef | None]]]
"""Other users' finalized signals: (user, choice per modality; None = none)."""


def near_duplicates(
    groups: np.ndarray | None,
    unit: np.ndarray,
    index: Mapping[BehaviorRef, int],
    max_similarity: float = 0.95,
) -> Near:
    """The near-duplicate rule of one modality's items: the same attribute group
    (:func:`~kuri_customizer.learning.preference.diversity.attribute_groups`; None: none) or unit-feature
    cosine ≥ ``max_similarity``. Items not in ``index`` are near-duplicates of nothing."""

    def near(a: BehaviorRef, b: BehaviorRef) -> bool:
        i, j = index.get(a), index.get(b)
        if i is None or j is None:
            return False
        if groups is not None and groups[i] == groups[j]:
            return True
        return float(unit[i] @ unit[j]) >= max_similarity

    return near


def whole_signal_triples(
    standardized: Scores,
    candidates: dict[Modality, list[BehaviorRef]],
    finals: Finals,
    *,
    top: int = 3,
    bonus: float = 0.5,
    near: Near | None = None,
) -> list[tuple[dict[Modality, BehaviorRef], float]]:
    """The ``top`` best whole signals that differ from each other, with their scores.

    Best first among those that share no part and no near-duplicate part with a better one;
    then, only when the candidates run out, the fallbacks of the module docstring (each
    level best first).

    Args:
        standardized: per modality, the row of each ref and the standardized scores.
        candidates: per modality, the parts to combine (best first); other users' finalized
            parts are added to them.
        finals: other users' finalized signals (user, choice per modality; None = none).
        top: how many triples.
        bonus: added per pair of parts some user finalized together (per such user).
        near: the near-duplicate rule for two parts of one modality (None: equal parts only).
    """
    cands = {m: list(v) for m, v in candidates.items()}
    mods = [m for m in MODALITIES if cands.get(m)]
    if not mods:
        return []
    together: dict[frozenset[BehaviorRef], int] = {}
    for _, choices in finals:
        parts = [
            r for m, r in choices.items() if r is not None and m in mods and r in standardized[m][0]
        ]
        for i, a in enumerate(parts):
            for b in parts[i + 1 :]:
                pair = frozenset((a, b))
                together[pair] = together.get(pair, 0) + 1
            if a not in cands[a.modality]:
                cands[a.modality].append(a)

    def score(combo: tuple[BehaviorRef, ...]) -> float:
        total = sum(
            float(standardized[r.modality][1][standardized[r.modality][0][r]]) for r in combo
        )
        for i, a in enumerate(combo):
            for b in combo[i + 1 :]:
                total += bonus * together.get(frozenset((a, b)), 0)
        return total

    scored = sorted(
        ((score(c), c) for c in itertools.product(*(cands[m] for m in mods))),
        key=lambda t: -t[0],
    )
    same = near or (lambda a, b: False)
    most_shared = max(len(mods) - 1, 1) - 1  # the rule before: not all but one in common

    def fits(
        combo: tuple[BehaviorRef, ...], shown: dict[Modality, BehaviorRef], level: int
    ) -> bool:
        shared = sum(shown[r.modality] == r for r in combo)
        if level == 2:
            return shared <= most_shared
        if shared:
            return False
        return level == 1 or not any(same(shown[r.modality], r) for r in combo)

    out: list[tuple[dict[Modality, BehaviorRef], float]] = []
    taken: set[tuple[BehaviorRef, ...]] = set()
    for level in (0, 1, 2):
        for value, combo in scored:
            if len(out) >= top:
                return out
            if combo in taken or not all(fits(combo, p, level) for p, _ in out):
                continue
            taken.add(combo)
            out.append(({r.modality: r for r in combo}, float(value)))
    return out


def explain_triple(
    parts: Mapping[Modality, BehaviorRef],
    finals: Finals,
    reasons: Mapping[BehaviorRef, Explanation | None],
    *,
    signal: str = "",
) -> SignalExplanation:
    """Why the whole signal ``parts`` is suggested: which other users finalized two or more of
    its parts together (users who finalized the same parts grouped), which finalized one of
    them, and each remaining part's own reason from ``reasons`` (what it resembles, or the
    signal word it matches)."""
    mine = {r for r in parts.values()}
    groups: dict[tuple[BehaviorRef, ...], list[str]] = {}
    alone: dict[BehaviorRef, list[str]] = {}
    for user, choices in finals:
        hit = tuple(r for m in MODALITIES if (r := choices.get(m)) is not None and r in mine)
        if len(hit) >= 2:
            groups.setdefault(hit, []).append(user)
        elif hit:
            alone.setdefault(hit[0], []).append(user)
    together = tuple(
        (tuple(users), refs)
        for refs, users in sorted(groups.items(), key=lambda kv: (-len(kv[0]), -len(kv[1])))
    )
    return SignalExplanation(
        tuple(
            PartReason(m, parts[m], reasons.get(parts[m]), tuple(alone.get(parts[m], ())))
            for m in MODALITIES
            if m in parts
        ),
        together,
        signal,
    )
