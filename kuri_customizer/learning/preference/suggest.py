"""Ranked, diverse, explained suggestions per user, signal and modality (thin glue).

    from kuri_customizer.learning.preference.providers import library_features_provider
    from kuri_customizer.learning.preference.suggest import Suggester
    sug = Suggester(store, library_features_provider(data_dir, lib, user="alice"), user="alice", seed=0)
    for s in sug.suggest("idle", "kinetic", top=5):
        print(s.ref, s.score, s.uncertainty, s.explanation.text if s.explanation else "")

Per (signal, modality) the suggester keeps a :class:`LinearBayesReward` over the current
library features (centred, scaled to mean norm 1). Its evidence comes from the store: quick
choices (3 options + "none of these"), rankings, and (only when ``exploration_weight`` > 0)
tries as weak evidence. :meth:`Suggester.sync` applies the events logged since the last call
incrementally — one SMC update, then the whole library is re-scored with mean_w·Φ and the
posterior covariance, no retraining and no full MCMC refresh. When the features change (a
retrained CLEA model) the posterior is rebuilt from the stored events.

A page action (an answer and the lists shown after it) runs inside :meth:`Suggester.batch`:
there an update that would temper in several rounds runs one resample-move and answers from
the reweighted cloud (``LinearBayesReward.update(..., max_moves=1)``); :meth:`Suggester.settle`
runs the rest after the action (the app: in the background), and any read after the batch
settles first, so what a read returns never depends on whether the background got there.

"Rejected" items, never suggested: every option of a "none of these" answer and the worst
item of each ranking.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.learning.features.tagfeatures import modality_records
from kuri_customizer.learning.preference.diversity import attribute_groups, diverse_top
from kuri_customizer.learning.preference.explain import (
    Explanation,
    SignalExplanation,
    shared_aspects,
)
from kuri_customizer.learning.preference.priors import default_prior
from kuri_customizer.learning.preference.providers import (
    FeaturesProvider,
    library_features_provider,
)
from kuri_customizer.learning.preference.queries import select_query
from kuri_customizer.learning.preference.rewards._threads import single_blas_thread
from kuri_customizer.learning.preference.rewards.evidence import (
    DEFAULT_RANKING_MODE,
    ChoiceEvidence,
    Evidence,
    ExplorationEvidence,
    RankingEvidence,
    RankingMode,
)
from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward
from kuri_customizer.learning.preference.whole_signal import (
    Near,
    explain_triple,
    near_duplicates,
    whole_signal_triples,
)
from kuri_customizer.names import (
    MODALITIES,
    BehaviorRef,
    Modality,
    Signal,
    parse_modality,
    parse_signal,
)

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader
    from kuri_customizer.store.protocols import EventReads


def default_suggester(
    store: EventReads,
    data_dir: Path,
    lib: LibraryReader,
    *,
    user: str,
    seed: int = 0,
    kinetic: str | None = None,
    **options: Any,
) -> Suggester:
    """The app's and the CLI's suggester: the library's features
    (:func:`library_features_provider`; ``kinetic`` names the kinetic set), the
    signal-semantics and population prior
    (:func:`kuri_customizer.learning.preference.priors.default_prior`) and the library for explanations
    and diversity; ``options`` go to :class:`Suggester`."""

    return Suggester(
        store,
        library_features_provider(data_dir, lib, user=user, kinetic=kinetic),
        user=user,
        seed=seed,
        prior=default_prior(data_dir, lib),
        library=lib,
        **options,
    )


@dataclass(frozen=True)
class Suggestion:
    """One suggested behavior."""

    ref: BehaviorRef
    """The behavior."""
    score: float
    """What the suggestions are ranked by (see :attr:`basis`): the posterior expected reward
    (features normalized to mean norm 1), or before any evidence a cosine similarity."""
    uncertainty: float
    """Posterior standard deviation of the reward."""
    explanation: Explanation | None
    """The nearest behavior this user chose/tried or others finalized, if any."""
    basis: str = "posterior"
    """``posterior`` (this user's answers and rankings), ``tries`` (none yet: similarity to what
    the user tried), ``population`` (nothing tried either: similarity to others' finalized
    behaviors), ``signal`` (none of these: the signal's meaning, see
    :mod:`kuri_customizer.learning.preference.priors`) or ``prior`` (no prior either: every score is 0).
    With a prior, the first three are blended with it (see :data:`PRIOR_BLEND`)."""


@dataclass(frozen=True)
class SignalSuggestion:
    """Whole-signal suggestions."""

    best: dict[Modality, Suggestion | None]
    """The best behavior per modality (None where the library has none)."""
    from_users: list[tuple[str, dict[Modality, BehaviorRef | None], float]]
    """Other users' finalized signals (user, choices, mean standardized score), best first."""
    triples: list[tuple[dict[Modality, BehaviorRef], float]] = field(default_factory=list)
    """Whole signals (one behavior per modality the library has), best first, with their
    score: the sum of each part's standardized ranking score plus :data:`TOGETHER_BONUS` per
    pair of parts other users finalized together for this signal. No two share a part or hold
    near-duplicate parts, as far as the candidates allow
    (:func:`~kuri_customizer.learning.preference.whole_signal.whole_signal_triples`)."""
    why: list[SignalExplanation] = field(default_factory=list)
    """Per triple (same order), why it is suggested (render it with the behaviors' names)."""


EVIDENCE_HALF = 10.0
"""Answers and rankings after which the evidence-free ordering (tries, population, signal
prior) weighs half as much as at the first answer: with n of them the score is
EVIDENCE_HALF / (EVIDENCE_HALF + n) · z(evidence-free) + z(posterior). Before, the first
answer replaced that ordering by a posterior of one 3-way choice, and find-rank got worse
with evidence (docs/evaluation.md, "Find-rank"). 3 → 10 with :data:`PRIOR_BLEND` .1 → .5 and
:data:`POPULATION_WITH_TRIES` 0 → 1, chosen together on the study's designers with grouped
folds (the selection never sees the fold it is scored on; docs/evaluation.md, "Blend
weights"): median find-rank k = 0 578 → 550, k = 1 881 → 633 (cross-validated)."""

PRIOR_BLEND = 0.5
"""Weight of the (standardized) signal prior added to the standardized score of tries and of
the population (and so, fading with answers, to the posterior's). .1 before signal
vocabulary v2 (then .5 lowered the final's percentile beside nearest-tried,
``benchmarks/bench_tries_real.py``); with v2's prior .5 is the grouped-fold choice (see
:data:`EVIDENCE_HALF`)."""

POPULATION_WITH_TRIES = 1.0
"""Weight of the (standardized) population ordering beside the standardized similarity to
the user's tries. 0 = the tries replace the population (before: on the study's designers
find-rank got worse with the first tried list, 578 → 881 at k = 1; docs/evaluation.md
"Find-rank")."""

TOGETHER_BONUS = 0.5
"""Whole-signal score per pair of parts other users finalized together (per user)."""


def _same_features(st: _State, refs: Sequence[BehaviorRef], raw: np.ndarray) -> bool:
    """True when a provider returned equal features in a new array (no rebuild needed)."""
    arr = np.asarray(raw)
    return (
        arr.shape == st.raw.shape
        and len(refs) == len(st.refs)
        and bool(np.array_equal(arr, st.raw))
        and all(BehaviorRef.parse(a) == b for a, b in zip(refs, st.refs, strict=True))
    )


@dataclass
class _State:
    refs: list[BehaviorRef]
    index: dict[BehaviorRef, int]
    raw: np.ndarray  # the provider's array (identity tells a feature change)
    feats: np.ndarray  # (N, d) normalized
    model: LinearBayesReward
    seen: set[tuple[str, int]] = field(default_factory=set)
    tried: dict[int, set[BehaviorRef]] = field(default_factory=dict)
    chosen: dict[BehaviorRef, str] = field(default_factory=dict)
    rejected: set[BehaviorRef] = field(default_factory=set)
    n_evidence: int = 0
    scores: np.ndarray | None = None
    sigma: np.ndarray | None = None
    prior: Any = None  # the provider's Prior (identity tells a change)
    prior_scores: np.ndarray | None = None  # (N,) aligned with refs
    prior_words: list[str] = field(default_factory=list)
    groups: np.ndarray | None = None  # attribute groups (diversity), computed on demand
    pending_batch: int | None = None  # the batch whose update left moves (model.pending)


class Suggester:
    """Suggestions for one user, from the store's events and the library's features.

    Args:
        store: a :class:`kuri_customizer.store.Store` (or anything with its read methods).
        features: the features provider (see :data:`FeaturesProvider`).
        user: the user's name.
        seed: seeds every posterior.
        beta: rationality of the user model.
        n_particles: SMC particles per posterior.
        chain_length: MALA chain length of the waste-free SMC moves (see
            :class:`LinearBayesReward`).
        population_ttl_s: how long other users' finalized signals are cached.
        exploration_weight: weight of a try as evidence (0 = tries are ignored; default).
        ranking_mode: ``plackett_luce`` (default) or ``pairs``.
        prior: what lists and suggestions start from before any evidence, blended in after
            (a :class:`kuri_customizer.learning.preference.priors.PriorProvider`; the app's and CLI's is
            :func:`kuri_customizer.learning.preference.priors.default_prior`). None: no prior (scores 0
            before evidence, the study designers' finals unused).
        library: the open library, for explanations that say what two behaviors share and
            for diversity by recipe attributes (None: by features only).
    """

    def __init__(
        self,
        store: EventReads,
        features: FeaturesProvider,
        *,
        user: str,
        seed: int = 0,
        beta: float = 20.0,
        n_particles: int = 768,
        chain_length: int = 6,
        population_ttl_s: float = 10.0,
        exploration_weight: float = 0.0,
        ranking_mode: RankingMode = DEFAULT_RANKING_MODE,
        prior: Any = None,
        library: LibraryReader | None = None,
    ) -> None:
        self.store = store
        self.prior = prior
        self.library = library
        self.features = features
        self.user = user
        self.seed = int(seed)
        self.beta = float(beta)
        self.n_particles = int(n_particles)
        self.chain_length = int(chain_length)
        self.population_ttl_s = float(population_ttl_s)
        self._population_cache: dict[
            tuple[Signal, Modality], tuple[float, list[tuple[BehaviorRef, str]]]
        ] = {}
        self.exploration_weight = float(exploration_weight)
        self.ranking_mode: RankingMode = ranking_mode
        self._states: dict[tuple[Signal, Modality], _State] = {}
        self._batch: int | None = None
        self._n_batches = 0

    # ------------------------------------------------------------------ batches
    @contextlib.contextmanager
    def batch(self) -> Iterator[None]:
        """One page action: inside, an update that tempers in several rounds runs its first
        resample-move only and the reads of the same batch use that interim posterior (every
        answer in, as weights); :meth:`settle` runs the rest. A read outside the batch, or in
        a later one, settles first. (A batch inside a batch is the outer one.)"""
        if self._batch is not None:
            yield
            return
        self._n_batches += 1
        self._batch = self._n_batches
        try:
            yield
        finally:
            self._batch = None

    def pending(self) -> bool:
        """Whether a finished batch left resample-moves for :meth:`settle`."""
        return any(
            st.model.pending and st.pending_batch != self._batch
            for st in list(self._states.values())
        )

    def settle(self) -> int:
        """Run the resample-moves that finished batches' updates left, and re-score those
        posteriors' libraries; how many posteriors. (The batch in progress keeps its own.)"""
        n = 0
        for st in list(self._states.values()):
            if st.model.pending and st.pending_batch != self._batch:
                self._settle(st)
                n += 1
        return n

    def _settle(self, st: _State) -> None:
        st.model.settle()
        st.pending_batch = None
        with single_blas_thread():
            st.scores = st.model.expected_reward(st.feats)
        st.sigma = None

    # ------------------------------------------------------------------ state
    def _state(self, signal: Signal, modality: Modality) -> _State:
        refs_raw, raw = self.features(modality, signal)
        st = self._states.get((signal, modality))
        if st is not None and (st.raw is raw or _same_features(st, refs_raw, raw)):
            st.raw = raw
            return st
        refs = [BehaviorRef.parse(r) for r in refs_raw]
        feats = np.asarray(raw, dtype=np.float64)
        if feats.ndim != 2 or feats.shape[0] != len(refs):
            raise ValidationError(
                f"features for {modality.value}: expected ({len(refs)}, d), got {feats.shape}"
            )
        if not np.all(np.isfinite(feats)):
            raise ValidationError(f"features for {modality.value}: contain NaN or inf")
        feats = feats - feats.mean(axis=0, keepdims=True)
        scale = float(np.mean(np.linalg.norm(feats, axis=1))) if len(refs) else 1.0
        feats = feats / (scale if scale > 0 else 1.0)
        key = (list(MODALITIES).index(modality) + 1) * 10 + list(Signal).index(signal)
        model = LinearBayesReward(
            feats.shape[1],
            n_particles=self.n_particles,
            rng=np.random.default_rng([self.seed, key]),
            beta=self.beta,
            chain_length=self.chain_length,
        )
        st = _State(refs, {r: i for i, r in enumerate(refs)}, raw, feats, model)
        self._states[(signal, modality)] = st
        self._sync(st, signal, modality)
        return st

    def prepare(self, signal: Signal | str, modality: Modality | str) -> None:
        """Compute or load the features of (signal, modality) — slow the first time — without
        touching any posterior (callers may run it outside the lock they hold for the rest)."""
        self.features(parse_modality(modality), parse_signal(signal))

    def model(self, signal: Signal | str, modality: Modality | str) -> LinearBayesReward:
        """The current posterior for (signal, modality), synced with the store."""
        return self._synced(signal, modality).model

    def sync(self, signal: Signal | str, modality: Modality | str) -> int:
        """Apply every event logged since the last call and re-score the library.

        Returns:
            How many new pieces of evidence the posterior took in.
        """
        sig, mod = parse_signal(signal), parse_modality(modality)
        before = self._states[(sig, mod)].n_evidence if (sig, mod) in self._states else 0
        return self._synced(sig, mod).n_evidence - before

    def _synced(self, signal: Signal | str, modality: Modality | str) -> _State:
        sig, mod = parse_signal(signal), parse_modality(modality)
        st = self._state(sig, mod)
        self._sync(st, sig, mod)
        return st

    def _sync(self, st: _State, signal: Signal, modality: Modality) -> None:
        if st.model.pending and (self._batch is None or st.pending_batch != self._batch):
            self._settle(st)
        evidence: list[Evidence] = []
        for qa in self.store.query_answers(user=self.user, signal=signal, modality=modality):
            if ("q", qa.id) in st.seen:
                continue
            st.seen.add(("q", qa.id))
            if not all(r in st.index for r in qa.options):
                continue
            idx = [st.index[r] for r in qa.options]
            if qa.choice is None:
                st.rejected.update(qa.options)
                evidence.append(ChoiceEvidence(st.feats[idx], None))
            elif qa.choice in qa.options:
                st.chosen.setdefault(qa.choice, "you chose")
                st.rejected.discard(qa.choice)  # a later choice overrides a "none of these"
                evidence.append(ChoiceEvidence(st.feats[idx], list(qa.options).index(qa.choice)))
        for rk in self.store.rankings(user=self.user, signal=signal, modality=modality):
            if ("r", rk.id) in st.seen:
                continue
            st.seen.add(("r", rk.id))
            if len(rk.worst_to_best) < 2 or not all(r in st.index for r in rk.worst_to_best):
                continue
            idx = [st.index[r] for r in rk.worst_to_best]
            st.rejected.add(rk.worst_to_best[0])
            st.rejected.discard(rk.worst_to_best[-1])
            st.chosen.setdefault(rk.worst_to_best[-1], "you ranked high")
            evidence.append(RankingEvidence(st.feats[idx], mode=self.ranking_mode))
        for ps in self.store.presented_sets(user=self.user, signal=signal, modality=modality):
            done = st.tried.setdefault(ps.id, set())
            for r in ps.explored:
                if r in done:
                    continue
                done.add(r)
                st.chosen.setdefault(r, "you tried")
                ign = [st.index[x] for x in ps.ignored if x in st.index]
                if self.exploration_weight > 0 and r in st.index and ign:
                    evidence.append(
                        ExplorationEvidence(
                            st.feats[st.index[r]], st.feats[ign], weight=self.exploration_weight
                        )
                    )
        if evidence:
            st.model.update(evidence, max_moves=None if self._batch is None else 1)
            st.pending_batch = self._batch if st.model.pending else None
            st.n_evidence += len(evidence)
        if evidence or st.scores is None:
            with single_blas_thread():
                st.scores = st.model.expected_reward(st.feats)
            st.sigma = None  # the whole library's uncertainty is computed on demand

    # -------------------------------------------------------------- scoring
    def scores(
        self, signal: Signal | str, modality: Modality | str
    ) -> tuple[list[BehaviorRef], np.ndarray, np.ndarray]:
        """(refs, expected reward (N,), uncertainty (N,)) of the whole library, synced."""
        st = self._synced(signal, modality)
        if st.sigma is None:
            with single_blas_thread():
                st.sigma = st.model.uncertainty(st.feats)
        assert st.scores is not None
        return st.refs, st.scores, st.sigma

    def n_evidence(self, signal: Signal | str, modality: Modality | str) -> int:
        """How many answers/rankings (and weighted tries) the posterior holds."""
        return self._synced(signal, modality).n_evidence

    def order(
        self, signal: Signal | str, modality: Modality | str, refs: Sequence[BehaviorRef]
    ) -> list[BehaviorRef]:
        """``refs`` sorted by :meth:`ranking`'s scores, best first (stable; unknown refs last;
        unchanged while every score is 0, i.e. no evidence and no prior)."""
        sig, mod = parse_signal(signal), parse_modality(modality)
        st = self._synced(sig, mod)
        scores, _, _ = self._ranking(st, sig, mod)
        return sorted(refs, key=lambda r: -float(scores[st.index[r]]) if r in st.index else np.inf)

    def top(self, signal: Signal | str, modality: Modality | str, n: int) -> list[BehaviorRef]:
        """The ``n`` best behaviors of the whole modality by :meth:`ranking` (rejected ones
        and, before any answer, tried ones last): the Explore list with an empty query."""
        sig, mod = parse_signal(signal), parse_modality(modality)
        st = self._synced(sig, mod)
        scores, allowed, _ = self._ranking(st, sig, mod)
        key = np.where(allowed, scores, scores - 1e9)
        idx = np.argsort(-key, kind="stable")[: max(int(n), 0)]
        return [st.refs[int(i)] for i in idx]

    def next_query(
        self, signal: Signal | str, modality: Modality | str, *, k: int = 3, pool_size: int = 500
    ) -> list[BehaviorRef]:
        """The k options of the next quick choice, by expected information gain over a pool
        drawn from :meth:`ranking`'s ordering (before any answer: its ``pool_size`` best)."""
        sig, mod = parse_signal(signal), parse_modality(modality)
        st = self._synced(sig, mod)
        rng = np.random.default_rng([self.seed, st.n_evidence, len(st.seen)])
        excl = np.array([st.index[r] for r in st.rejected if r in st.index], dtype=np.int64)
        scores, _, basis = self._ranking(st, sig, mod)
        # before any answer the pool is the best of the ordering (the signal's prior, tries or
        # the population); after, its 50 best plus a uniform rest
        n_top = pool_size if st.n_evidence == 0 and basis != "prior" else 50
        idx = select_query(
            st.model,
            st.feats,
            k=k,
            pool_size=pool_size,
            rng=rng,
            exclude=excl,
            scores=scores,
            n_top=n_top,
        )
        return [st.refs[i] for i in idx]

    def _exemplars(
        self, st: _State, signal: Signal, modality: Modality
    ) -> list[tuple[BehaviorRef, str]]:
        out: list[tuple[BehaviorRef, str]] = [(r, src) for r, src in st.chosen.items()]
        try:
            mine = self.store.final_signals(self.user).get(signal, {}).get(modality)
        except NotFoundError:
            mine = None
        if mine is not None:
            out.insert(0, (mine, "you finalized"))
        out.extend(self._population(signal, modality))
        return [(r, src) for r, src in out if r in st.index]

    def _population(self, signal: Signal, modality: Modality) -> list[tuple[BehaviorRef, str]]:
        """Other users' finalized behaviors for (signal, modality), then the study designers'
        (when the prior knows them), cached a few seconds."""
        now = time.monotonic()
        hit = self._population_cache.get((signal, modality))
        if hit is not None and now - hit[0] < self.population_ttl_s:
            return hit[1]
        found: list[tuple[BehaviorRef, str]] = []
        for u in self.store.list_users():
            if u.name == self.user:
                continue
            ref = self.store.final_signals(u.name).get(signal, {}).get(modality)
            if ref is not None:
                found.append((ref, f"finalized by {u.name}"))
        if self.prior is not None and hasattr(self.prior, "designer_finals"):
            found.extend(
                (r, "finalized by a study designer")
                for r in self.prior.designer_finals(signal, modality)
            )
        self._population_cache[(signal, modality)] = (now, found)
        return found

    def _prior(self, st: _State, signal: Signal, modality: Modality) -> np.ndarray | None:
        """The prior's standardized scores aligned with ``st.refs`` (0 for refs it lacks)."""
        if self.prior is None:
            return None
        p = self.prior.prior(signal, modality)
        if p is None:
            return None
        if p is not st.prior:
            pos = {r: i for i, r in enumerate(p.refs)}
            rows = [pos.get(r, -1) for r in st.refs]
            vals = np.asarray(p.scores, dtype=np.float64)
            st.prior_scores = np.array([vals[i] if i >= 0 else 0.0 for i in rows])
            st.prior_words = [p.words[i] if i >= 0 else "" for i in rows]
            st.prior = p
        return st.prior_scores

    def ranking(
        self, signal: Signal | str, modality: Modality | str
    ) -> tuple[list[BehaviorRef], np.ndarray, np.ndarray, str]:
        """The whole modality's ordering, as :meth:`suggest` ranks it before diversity.

        Returns:
            (refs in library order, scores (N,) higher is better, allowed (N,) bool — False
            for rejected items and, before any answer, for the ones already tried — and the
            scores' basis, see :attr:`Suggestion.basis`).
        """
        sig, mod = parse_signal(signal), parse_modality(modality)
        st = self._synced(sig, mod)
        scores, allowed, basis = self._ranking(st, sig, mod)
        return list(st.refs), scores, allowed, basis

    def _ranking(
        self, st: _State, signal: Signal, modality: Modality
    ) -> tuple[np.ndarray, np.ndarray, str]:
        """Scores of the whole modality (see :meth:`ranking`).

        Without answers or rankings: the highest cosine to a tried item (``tries``; plus
        :data:`POPULATION_WITH_TRIES` × the population's ordering, both standardized, when
        there is a population), else the mean cosine to the population's finals
        (``population``), else the prior
        (``signal``), else 0 (``prior``). A prior is added to the first two with weight
        :data:`PRIOR_BLEND` (both standardized). With n answers and rankings the score is
        the posterior's (standardized) plus that evidence-free ordering weighted
        :data:`EVIDENCE_HALF` / (EVIDENCE_HALF + n): answers refine it and take over as they
        accumulate.
        """
        assert st.scores is not None
        n = len(st.refs)
        scores = st.scores.copy()
        basis = "posterior"
        allowed = np.ones(n, dtype=bool)
        prior = self._prior(st, signal, modality) if n else None
        if n:
            unit = _unit(st.feats)
            tried = sorted({st.index[r] for rs in st.tried.values() for r in rs if r in st.index})
            pop = [
                st.index[r]
                for r, src in self._exemplars(st, signal, modality)
                if src.startswith("finalized by")
            ]
            if tried:  # what resembles the user's tries (study 1: the best no-answer guess)
                scores = (unit @ unit[tried].T).max(axis=1)
                if pop and POPULATION_WITH_TRIES > 0:  # tries refine the population's ordering
                    scores = _z(scores) + POPULATION_WITH_TRIES * _z(
                        (unit @ unit[pop].T).mean(axis=1)
                    )
                if st.n_evidence == 0:
                    allowed[tried] = False  # they know those already
                basis = "tries"
            elif pop:
                scores = (unit @ unit[pop].T).mean(axis=1)
                basis = "population"
            elif prior is not None:
                scores = prior.copy()
                basis = "signal"
            else:
                scores = np.zeros(n)
                basis = "prior"
            if prior is not None and basis in ("tries", "population"):
                scores = _z(scores) + PRIOR_BLEND * prior
            if st.n_evidence:  # answers refine the evidence-free ordering, not replace it
                keep = EVIDENCE_HALF / (EVIDENCE_HALF + st.n_evidence)
                scores = keep * _z(scores) + _z(st.scores)
                basis = "posterior"
        for r in st.rejected:
            if r in st.index:
                allowed[st.index[r]] = False
        return scores, allowed, basis

    def _groups(self, st: _State) -> np.ndarray | None:
        if self.library is None:
            return None
        if st.groups is None or st.groups.shape[0] != len(st.refs):
            refs, recs = modality_records(self.library, st.refs[0].modality)
            if refs != st.refs:
                recs = self.library.get_many(st.refs)
            st.groups = attribute_groups(recs)
        return st.groups

    def suggest(
        self,
        signal: Signal | str,
        modality: Modality | str,
        *,
        top: int = 5,
        diversity: float = 0.3,
        n_candidates: int = 200,
        max_similarity: float = 0.95,
    ) -> list[Suggestion]:
        """The top behaviors for this user, diverse and explained.

        Ranked by :meth:`ranking`; greedy maximal marginal relevance over the
        ``n_candidates`` best items (:func:`kuri_customizer.learning.preference.diversity.diverse_top`):
        no two picks more similar than ``max_similarity``, none two built-in variants that
        differ only in easing, palette, timbre or tempo (when the suggester has the library),
        and a full ``top`` even when the best are near-duplicates. Rejected items never
        appear. Each is explained by the behavior it resembles most among what the user
        chose, ranked, tried or finalized and others finalized, and in what
        (:mod:`kuri_customizer.learning.preference.explain`); before any of those, by the signal word it
        matches.
        """
        if top < 1:
            raise ValidationError(f"top: expected ≥ 1, got {top}")
        if not 0.0 <= diversity <= 1.0:
            raise ValidationError(f"diversity: expected 0..1, got {diversity}")
        sig, mod = parse_signal(signal), parse_modality(modality)
        st = self._synced(sig, mod)
        if not st.refs:
            return []
        scores, allowed, basis = self._ranking(st, sig, mod)
        exemplars = self._exemplars(st, sig, mod)
        unit = _unit(st.feats)
        chosen_ids = diverse_top(
            scores,
            unit,
            allowed,
            top=top,
            diversity=diversity,
            n_candidates=n_candidates,
            max_similarity=max_similarity,
            groups=self._groups(st),
        )
        sigma = (
            st.model.uncertainty(st.feats[chosen_ids]) if st.sigma is None else st.sigma[chosen_ids]
        )
        explanations = self._explain(st, sig, unit, chosen_ids, exemplars)
        return [
            Suggestion(st.refs[i], float(scores[i]), float(sigma[k]), explanations[k], basis)
            for k, i in enumerate(chosen_ids)
        ]

    def _explain(
        self,
        st: _State,
        signal: Signal,
        unit: np.ndarray,
        ids: list[int],
        exemplars: list[tuple[BehaviorRef, str]],
    ) -> list[Explanation | None]:
        """Per pick: the most similar exemplar (other than itself) and what they share; an
        exemplar already used for an earlier pick is passed over for the next most similar
        one when that is nearly as close (within .05), so five picks get five reasons."""
        ex_idx = np.array([st.index[r] for r, _ in exemplars], dtype=np.int64)
        recs: dict[BehaviorRef, Any] = {}
        if self.library is not None:
            need = [st.refs[i] for i in ids] + [r for r, _ in exemplars]
            recs = {b.ref: b for b in self.library.get_many(list(dict.fromkeys(need)))}
        used: set[int] = set()
        out: list[Explanation | None] = []
        for i in ids:
            mask = ex_idx != i
            if not mask.any():
                word = st.prior_words[i] if st.prior_words else ""
                out.append(
                    Explanation(None, 0.0, "signal", word=word, signal=signal.label)
                    if st.prior is not None
                    else None
                )
                continue
            cand = np.flatnonzero(mask)
            sims = unit[ex_idx[cand]] @ unit[i]
            order = np.argsort(-sims, kind="stable")
            j = int(order[0])
            for k in order[1:]:
                if sims[k] < sims[order[0]] - 0.05:
                    break
                if int(cand[j]) in used and int(cand[k]) not in used:
                    j = int(k)
                    break
            used.add(int(cand[j]))
            ref, src = exemplars[int(cand[j])]
            a, b = recs.get(st.refs[i]), recs.get(ref)
            shared = shared_aspects(a, b) if a is not None and b is not None else ()
            out.append(Explanation(ref, float(sims[j]), src, shared=shared))
        return out

    def suggest_signal(
        self,
        signal: Signal | str,
        *,
        top_users: int = 3,
        top_triples: int = 3,
        pool: int = 8,
        max_similarity: float = 0.95,
    ) -> SignalSuggestion:
        """Best behavior per modality, whole-signal triples, and other users' finalized
        signals scored for this user.

        Triples are drawn from each modality's ``pool`` suggestions (:meth:`suggest`: diverse)
        plus the parts of other users' finals for the signal, scored by the sum of the parts'
        standardized :meth:`ranking` scores plus :data:`TOGETHER_BONUS` for each pair of parts
        that another user finalized together. No two shown triples share a part or hold two
        near-duplicates of one modality (:meth:`suggest`'s rule: variants of one recipe, or
        feature cosine ≥ ``max_similarity``) while the candidates allow; each is explained by
        :func:`~kuri_customizer.learning.preference.whole_signal.explain_triple`.
        """
        sig = parse_signal(signal)
        best: dict[Modality, Suggestion | None] = {}
        standardized: dict[Modality, tuple[dict[BehaviorRef, int], np.ndarray]] = {}
        cands: dict[Modality, list[BehaviorRef]] = {}
        near_in: dict[Modality, Near] = {}
        reasons: dict[BehaviorRef, Explanation | None] = {}
        for mod in MODALITIES:
            picks = self.suggest(sig, mod, top=pool)  # diverse: no two variants of one recipe
            best[mod] = picks[0] if picks else None
            st = self._synced(sig, mod)
            if not st.refs:
                continue
            sc, _, _ = self._ranking(st, sig, mod)
            standardized[mod] = (st.index, _z(sc))
            cands[mod] = [p.ref for p in picks]
            reasons.update((p.ref, p.explanation) for p in picks)
            near_in[mod] = near_duplicates(
                self._groups(st), _unit(st.feats), st.index, max_similarity
            )
        finals: list[tuple[str, dict[Modality, BehaviorRef | None]]] = []
        for u in self.store.list_users():
            if u.name == self.user:
                continue
            choices = self.store.final_signals(u.name).get(sig)
            if choices:
                finals.append((u.name, dict(choices)))
        ranked: list[tuple[str, dict[Modality, BehaviorRef | None], float]] = []
        for name, choices in finals:
            vals = [
                float(standardized[m][1][standardized[m][0][r]])
                for m, r in choices.items()
                if r is not None and m in standardized and r in standardized[m][0]
            ]
            if vals:
                ranked.append((name, choices, float(np.mean(vals))))
        ranked.sort(key=lambda t: -t[2])
        triples = whole_signal_triples(
            standardized, cands, finals, top=top_triples, bonus=TOGETHER_BONUS,
            near=lambda a, b: a.modality in near_in and near_in[a.modality](a, b),
        )  # fmt: skip
        why = [explain_triple(parts, finals, reasons, signal=sig.label) for parts, _ in triples]
        return SignalSuggestion(best, ranked[:top_users], triples, why)


def _unit(feats: np.ndarray) -> np.ndarray:
    return feats / np.maximum(np.linalg.norm(feats, axis=1, keepdims=True), 1e-12)


def _z(x: np.ndarray) -> np.ndarray:
    sd = float(x.std()) if x.size else 0.0
    return (x - x.mean()) / sd if sd > 1e-12 else np.zeros_like(x, dtype=np.float64)
