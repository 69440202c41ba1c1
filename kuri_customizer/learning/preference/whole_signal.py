"""Whole-signal suggestions: a visual + auditory + kinetic triple for one signal (pure).

Each part comes from its modality's best candidates; a triple's score is the sum of its parts'
standardized ranking scores plus ``bonus`` for every pair of its parts that another user
finalized together for the signal (so a combination people settled on rises). Triples that
repeat all but one part of a better triple are skipped, so the few shown are different signals.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from kuri_customizer.names import MODALITIES, BehaviorRef, Modality

Scores = dict[Modality, tuple[dict[BehaviorRef, int], np.ndarray]]
"""Per modality: (ref → row, standardized scores (N,))."""


def whole_signal_triples(
    standardized: Scores,
    candidates: dict[Modality, list[BehaviorRef]],
    finals: Sequence[tuple[str, dict[Modality, BehaviorRef | None]]],
    *,
    top: int = 3,
    bonus: float = 0.5,
) -> list[tuple[dict[Modality, BehaviorRef], float]]:
    """The ``top`` best whole signals, best first, with their scores.

    Args:
        standardized: per modality, the row of each ref and the standardized scores.
        candidates: per modality, the parts to combine (best first); other users' finalized
            parts are added to them.
        finals: other users' finalized signals (user, choice per modality; None = none).
        top: how many triples.
        bonus: added per pair of parts some user finalized together (per such user).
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
    out: list[tuple[dict[Modality, BehaviorRef], float]] = []
    for value, combo in scored:
        if len(out) >= top:
            break
        near = max(len(combo) - 1, 1)
        if any(sum(p.get(r.modality) == r for r in combo) >= near for p, _ in out):
            continue
        out.append(({r.modality: r for r in combo}, float(value)))
    return out
