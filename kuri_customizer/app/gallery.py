"""The Explore gallery's default list and the five to rank, diverse and signal-aware.

The ordering is the learning layer's (:class:`~kuri_customizer.learning.preference.suggest.Suggester`:
the signal's prior before any evidence, refined by the user's answers); its
:meth:`~kuri_customizer.learning.preference.suggest.Suggester.suggest` already spreads the first picks
with maximal marginal relevance and a near-duplicate cut
(:func:`kuri_customizer.learning.preference.diversity.diverse_top`: no two built-in variants that differ
only in easing, palette, timbre or tempo). Here that diverse head is put first and the rest of
the ordering follows, so the first screen of the gallery is not five easings of one movement.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from kuri_customizer.library.records import Behavior
from kuri_customizer.library.search import synonyms, words
from kuri_customizer.names import BehaviorRef, Modality, Signal

if TYPE_CHECKING:
    from kuri_customizer.learning.preference.protocols import Ordering, SuggesterSurface

_TOKEN = re.compile(r"[a-z0-9][a-z0-9_\-]*")

FIRST_SCREEN = 12
"""Options of the gallery's first screen picked to be unlike each other."""
GALLERY_DIVERSITY = 0.5
"""Maximal-marginal-relevance weight of dissimilarity for that first screen (the
Suggestions panel's default is .3): a person browsing wants variety first."""


def default_refs(
    suggester: Ordering, signal: Signal, modality: Modality, n: int
) -> list[BehaviorRef]:
    """The ``n`` refs of the empty-query gallery: a diverse head of :data:`FIRST_SCREEN`
    picks, then the rest of the suggester's ordering (no repeats)."""
    head: list[BehaviorRef] = []
    suggest = getattr(suggester, "suggest", None)
    if suggest is not None:
        picks = suggest(signal, modality, top=min(n, FIRST_SCREEN), diversity=GALLERY_DIVERSITY)
        head = [BehaviorRef.parse(s.ref) for s in picks]
    seen = set(head)
    rest = [r for r in suggester.top(signal, modality, n + len(head)) if r not in seen]
    return (head + rest)[:n]


def rank_refs(
    suggester: SuggesterSurface, signal: Signal, modality: Modality, k: int
) -> list[BehaviorRef]:
    """``k`` options to rank: the most informative query of the user's model (expected
    information gain, :meth:`Suggester.next_query`) among a diverse pool, so a ranking
    both teaches the model and compares behaviors that differ."""
    refs = [BehaviorRef.parse(r) for r in suggester.next_query(signal, modality, k=k)]
    if len(set(refs)) == k:
        return refs
    return [BehaviorRef.parse(s.ref) for s in suggester.suggest(signal, modality, top=k)]


def query_tiers(query: str, behaviors: Sequence[Behavior]) -> dict[BehaviorRef, int]:
    """Per behavior, how well its name, tags and description hold the query's words: 2 per
    word they hold (or a word it begins), 1 per word only a synonym of which they hold."""

    groups = [synonyms(w) for w in dict.fromkeys(words(query))]
    out: dict[BehaviorRef, int] = {}
    for b in behaviors:
        tokens = set(b.tags) | set(_TOKEN.findall(f"{b.name} {b.description}".lower()))
        out[b.ref] = sum(
            2
            if any(t.startswith(group[0]) for t in tokens)
            else int(any(t.startswith(g) for g in group[1:] for t in tokens))
            for group in groups
        )
    return out


MATCH_WORDS = ((0.99, "strong match"), (0.95, "good match"))
"""Share of the modality a suggestion scores above, and the word a person reads for it;
below the last: "possible"."""


def match_word(share: float) -> str:
    """ "strong match", "good match" or "possible" for a score above ``share`` of the library."""
    for cut, word in MATCH_WORDS:
        if share >= cut:
            return word
    return "possible"


def shares(
    suggester: SuggesterSurface, signal: Signal, modality: Modality
) -> dict[BehaviorRef, float]:
    """Per behavior of the modality, the share of the library it scores strictly above
    (0..1) in the suggester's ordering (all 0 before the ordering knows anything)."""

    refs, scores, _, _ = suggester.ranking(signal, modality)
    scores = np.asarray(scores, dtype=np.float64)
    below = np.searchsorted(np.sort(scores), scores, side="left")  # ties share nothing
    share = below / max(len(refs) - 1, 1)
    return {r: float(share[i]) for i, r in enumerate(refs)}
