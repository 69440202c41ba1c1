"""Find-rank of study 2's ranking participants: where their favorite lands after n pairs.

    cases = ranking_cases(study_dir, Modality.KINETIC, known=set(data.refs))
    res = run_ranking_find(data, cases, s, feats_of=..., prior=prior)      # a FindResult

Each study-2 participant ranked 10 trials of 5 behaviors of one modality for one signal
(:mod:`kuri_customizer.evaluation.ranking`); their favorite is the best item of trial 9. Their
100 ordered pairs (10 per trial), **with every pair that holds the favorite removed** (the
default of the paper-protocol runs: a learner told "the favorite beats x" is told the answer),
are shuffled (seeded per participant) and the first n = 0, 10, 30, 70 (fewer when fewer are
left) go into the app's :class:`~kuri_customizer.learning.preference.suggest.Suggester` as two-item
rankings (``Store.log_ranking``, worse first). Find-rank = the mid-rank of the favorite in
:meth:`~kuri_customizer.learning.preference.suggest.Suggester.ranking` over the whole modality.

The population are study 1's 25 designers (other people than study 2's): their finals are the
other users' finals. The study chose each trial's items as nearest neighbours of designers'
finals under a feature method (the ``condition`` column), so a population prior built from
those finals is favoured by construction; rows carry the favorite's condition (read from the
non-super trials, whose labels are reliable) so the report splits by it, the ``random``
condition apart.
"""

from __future__ import annotations

import hashlib
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.evaluation.find import (
    FRESH,
    FindResult,
    _key,
    _OwnOnly,
    _provider,
    make_suggester,
    mid_rank,
)
from kuri_customizer.evaluation.ranking import load_rankings, participant_pairs
from kuri_customizer.learning.study import DEFAULT_COLLECTIONS, SUPER_TRIALS
from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.store import Store

PAIR_COUNTS: tuple[int, ...] = (0, 10, 30, 70)
"""Training pairs after which the favorite's rank is measured."""


@dataclass(frozen=True)
class RankingCase:
    """One study-2 participant."""

    user: str
    """``rank:12``."""
    signal: Signal
    modality: Modality
    favorite: BehaviorRef
    condition: str
    """The feature method whose neighbour the favorite was (``unknown`` if only in super
    trials)."""
    pairs: tuple[tuple[BehaviorRef, BehaviorRef], ...]
    """(worse, better), seeded shuffle, none holding the favorite."""
    n_removed: int
    """Pairs dropped because they hold the favorite."""


def ranking_cases(
    study_dir: Path, modality: Modality, *, known: set[BehaviorRef], seed: int = 0
) -> tuple[list[RankingCase], list[str]]:
    """Study 2's participants of ``modality`` whose items are all in ``known``; and notes."""

    collection = DEFAULT_COLLECTIONS[modality]
    cases: list[RankingCase] = []
    notes: list[str] = []
    for p in load_rankings(study_dir, modality=modality):
        ref = {i: BehaviorRef(collection, modality, int(i)) for i in p.items}
        if not all(r in known for r in ref.values()):
            notes.append(f"ranking participant {p.pid}: items not in the library; skipped")
            continue
        cond = "unknown"
        for t, (items, conds) in enumerate(zip(p.trials, p.conditions, strict=False)):
            if t not in SUPER_TRIALS and p.favorite in items:
                cond = str(conds[list(items).index(p.favorite)])
                break
        pairs = [(int(a), int(b)) for a, b in participant_pairs(p)]
        kept = [(ref[a], ref[b]) for a, b in pairs if p.favorite not in (a, b)]
        h = int(hashlib.sha256(f"rank:{p.pid}".encode()).hexdigest()[:8], 16)
        order = np.random.default_rng([seed, h]).permutation(len(kept))
        cases.append(RankingCase(
            f"rank:{p.pid}", p.signal, modality, ref[p.favorite], cond,
            tuple(kept[int(i)] for i in order), len(pairs) - len(kept),
        ))  # fmt: skip
    return cases, notes


def run_ranking_find(
    data: Any,
    cases: list[RankingCase],
    s: Any,
    *,
    feats_of: dict[str, Any],
    prior: Any,
    progress: Callable[[str], None] | None = None,
) -> Any:
    """Replay every participant's first n pairs through the app's suggester, per method.

    Args:
        data: the study-1 :class:`~kuri_customizer.evaluation.find.FindData` of the modality
            (refs, and the designers' finals as the population).
        cases: from :func:`ranking_cases`.
        s: the run's :class:`~kuri_customizer.evaluation.find.FindSettings` (methods, seed).
        feats_of: method → features (``{None: (N, d)}`` or per signal); folded methods are
            not used here (study 2's people are in no study-1 fold).
        prior: the app's signal prior (or None).
    """

    say = progress or (lambda _m: None)
    c0, w0 = time.process_time(), time.perf_counter()
    res = FindResult("ranking", data.modality, s)
    index = {r: i for i, r in enumerate(data.refs)}
    n = len(data.refs)
    with tempfile.TemporaryDirectory(prefix="kuri-find-rank-") as tmp:
        for u_i, c in enumerate(cases):
            store = Store.open(Path(tmp) / f"r{u_i}")
            try:
                for other, per in data.finals.items():
                    for sig, ref in per.items():
                        store.finalize(other, sig, data.modality, ref)
                target = index[c.favorite]
                for k in PAIR_COUNTS:
                    if k > len(c.pairs):
                        continue
                    name = f"find:{c.user}:n{k}"
                    for worse, better in c.pairs[:k]:
                        store.log_ranking(name, c.signal, c.modality, [worse, better])
                    base = {"population": "ranking", "modality": data.modality.value,
                            "user": c.user, "signal": c.signal.value, "k": str(k), "draw": 0,
                            "n_items": n, "shown": c.condition != "random", "n_pool": k,
                            "fold": -1, "condition": c.condition}  # fmt: skip
                    for m in s.methods:
                        if m == "id":
                            rank, basis = float(target + 1), "id"
                        elif m == "random":
                            h = int(_key(c.user, c.signal.value, k, 0)[:8], 16)
                            perm = np.random.default_rng([s.seed, h]).permutation(n)
                            rank, basis = float(np.flatnonzero(perm == target)[0] + 1), "random"
                        elif m in feats_of:
                            seen = _OwnOnly(store, name) if m in FRESH else store
                            sug = make_suggester(seen, _provider(data.refs, feats_of[m]),
                                                 user=name, seed=s.seed,
                                                 n_particles=s.n_particles, prior=prior)  # fmt: skip
                            refs, scores, allowed, basis = sug.ranking(c.signal, c.modality)
                            assert refs[target] == c.favorite
                            rank = mid_rank(scores, allowed, target)
                        else:
                            continue
                        res.rows.append({**base, "method": m, "rank": rank, "basis": basis})
            finally:
                store.close()
            say(f"ranking/{data.modality.value}: {c.user} done ({u_i + 1}/{len(cases)})")
    res.seconds = time.perf_counter() - w0
    res.cpu_seconds = time.process_time() - c0
    return res


def by_condition(res: Any, method: str, k: str) -> dict[str, list[float]]:
    """Favorite's find-rank per condition (the favorite's feature method) at ``k`` pairs."""
    out: dict[str, list[float]] = {}
    for r in res.rows:
        if r["method"] == method and str(r["k"]) == k:
            out.setdefault(str(r.get("condition", "unknown")), []).append(float(r["rank"]))
    return out
