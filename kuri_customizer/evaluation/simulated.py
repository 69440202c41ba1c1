"""Simulated study participants whose hidden preferences are known.

    model = PopulationModel.create(A.shape[1], seed=0)          # the "world": per-signal means
    pop = simulate_population(A, ids, Modality.KINETIC, model=model, n_users=24, seed=1)
    pop.sets          # presented sets like the study's exploration table (with timestamps)
    rankings = simulate_rankings(pop.users, n_items=len(A), seed=2)

The user model (documented in docs/evaluation.md):

- Attributes ``A`` (N, a) describe every library item (``attributes.recipe_attributes``).
- A world draws one mean preference vector per signal, ``mu_s = sqrt(rho)·g + sqrt(1-rho)·h_s``
  with ``g, h_s ~ N(0, I_a)`` (signals share part of their taste). A user designing signal ``s``
  has ``w = mu_s + sigma·z``, ``z ~ N(0, I_a)``. Utility ``u(i) = A[i]·w``, rescaled so that over
  the whole library it has standard deviation 1 (temperatures are in those units).
- Drift: early in a session a user is less sure; their working weight moves linearly from
  ``w + drift·z0`` (at progress 0) to ``w`` (at progress 1). The rankings use ``w``.
- Explore: given a shown list (≤ 100), the user tries ``k = min(1 + Poisson(lam), |shown|)``
  items, drawn without replacement with probability ∝ exp(u/T_explore) (Gumbel top-k).
- Choose among 3 options: softmax over the options' utilities plus a "none of these" option
  whose utility is the user's ``none_quantile`` library quantile: P(k) ∝ exp(u_k/T_choice).
- Rank 5 items: Plackett–Luce with temperature T_rank (Bradley–Terry noise): sort by
  ``u/T_rank + Gumbel``; returned worst to best.

Training and evaluation populations share the world (same ``PopulationModel``) but are
different people: they come from different seeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.learning.study import ExplorationSet
from kuri_customizer.names import BUILTIN, SIGNALS, BehaviorRef, Modality, Signal, parse_signal

if TYPE_CHECKING:
    from kuri_customizer.learning.study import ExplorationSet


@dataclass(frozen=True)
class PopulationModel:
    """The shared structure of a simulated population: one mean preference per signal."""

    means: dict[Signal, np.ndarray]
    """Signal → mean preference vector, shape (a,)."""
    individual_scale: float = 0.7
    """sigma: standard deviation of a person's deviation from their signal's mean."""
    drift: float = 0.5
    """Scale of the extra uncertainty at the start of a session (0 = no drift)."""
    temperature_explore: float = 0.5
    """Softmax temperature of which shown items get tried (library-std units)."""
    temperature_choice: float = 0.3
    """Softmax temperature of 3-option query answers."""
    temperature_rank: float = 0.3
    """Plackett–Luce (Bradley–Terry) temperature of rankings."""
    none_quantile: float = 0.6
    """Library quantile of a user's utility that the "none of these" option is worth."""
    tries_mean: float = 2.5
    """lam: extra tries per shown list beyond the first (Poisson mean)."""

    @classmethod
    def create(
        cls, n_attributes: int, *, seed: int, signal_correlation: float = 0.3, **options: float
    ) -> PopulationModel:
        """Draw a world: per-signal means over ``n_attributes`` attributes.

        Args:
            n_attributes: a, the number of attribute columns.
            seed: the world's seed (share it between training and evaluation populations).
            signal_correlation: rho, the share of taste common to all signals.
            **options: any other field of this dataclass (temperatures, scales).
        """
        if n_attributes < 1:
            raise KuriError("simulated users: attributes need at least one column")
        if not 0.0 <= signal_correlation <= 1.0:
            raise KuriError("simulated users: signal_correlation must be in [0, 1]")
        rng = np.random.default_rng(seed)
        common = rng.standard_normal(n_attributes)
        means = {
            s: np.sqrt(signal_correlation) * common
            + np.sqrt(1.0 - signal_correlation) * rng.standard_normal(n_attributes)
            for s in SIGNALS
        }
        return cls(means=means, **options)  # type: ignore[arg-type]


class SimulatedUser:
    """One simulated participant designing one signal in one modality."""

    def __init__(
        self,
        attributes: np.ndarray,
        *,
        signal: Signal | str,
        rng: np.random.Generator,
        model: PopulationModel | None = None,
        weights: np.ndarray | None = None,
        pid: int = 0,
    ) -> None:
        """Draw a person.

        Args:
            attributes: A, shape (N, a), the library items' attributes.
            signal: the signal this person designs.
            rng: draws the person's individual variation.
            model: the population; a neutral one (zero means) when omitted.
            weights: fix the hidden preference w, shape (a,), instead of drawing it.
            pid: participant id used in the records this user produces.
        """
        A = np.asarray(attributes, dtype=np.float64)
        if A.ndim != 2 or A.shape[0] < 2 or A.shape[1] < 1:
            raise KuriError(f"simulated user: attributes must be (N>=2, a>=1), got {A.shape}")
        self.attributes = A
        self.signal = parse_signal(signal)
        self.pid = int(pid)
        a = A.shape[1]
        self.model = model or PopulationModel(means={s: np.zeros(a) for s in SIGNALS})
        mean = self.model.means[self.signal]
        if mean.shape != (a,):
            raise KuriError(f"simulated user: model has {mean.shape[0]} attributes, A has {a}")
        if weights is None:
            w = mean + self.model.individual_scale * rng.standard_normal(a)
        else:
            w = np.asarray(weights, dtype=np.float64)
            if w.shape != (a,):
                raise KuriError(f"simulated user: weights must have shape ({a},)")
        self._z0 = rng.standard_normal(a)
        self.weights = w
        raw = A @ w
        self._scale = float(raw.std()) or 1.0
        self._offset = float(raw.mean())
        self.none_utility = float(
            np.quantile(self.utility(np.arange(len(A))), self.model.none_quantile)
        )

    def _weights_at(self, progress: float) -> np.ndarray:
        p = float(np.clip(progress, 0.0, 1.0))
        return self.weights + (1.0 - p) * self.model.drift * self._z0

    def utility(
        self, idx: np.ndarray | Sequence[int] | int, *, progress: float = 1.0
    ) -> np.ndarray:
        """Utilities of items ``idx`` (rows of A), library-standardized; shape of ``idx``."""
        w = self._weights_at(progress)
        return (self.attributes[np.asarray(idx)] @ w - self._offset) / self._scale

    def explore(
        self,
        shown_idx: Sequence[int] | np.ndarray,
        rng: np.random.Generator,
        *,
        progress: float = 1.0,
    ) -> np.ndarray:
        """Items tried from a shown list: Gumbel top-k at T_explore, k = 1 + Poisson(lam).

        Returns:
            The tried items (subset of ``shown_idx``, in the order tried), shape (k,).
        """
        shown = np.asarray(shown_idx, dtype=np.int64)
        if shown.size == 0:
            return shown
        k = int(min(1 + rng.poisson(self.model.tries_mean), shown.size))
        u = self.utility(shown, progress=progress) / self.model.temperature_explore
        keys = u + rng.gumbel(size=shown.size)
        return shown[np.argsort(-keys)[:k]]

    def choice_probabilities(
        self, options_idx: Sequence[int] | np.ndarray, *, progress: float = 1.0
    ) -> np.ndarray:
        """P(option k) for k = 0..K-1 and P(none) last; shape (K + 1,)."""
        u = np.append(self.utility(np.asarray(options_idx), progress=progress), self.none_utility)
        z = u / self.model.temperature_choice
        z = np.exp(z - z.max())
        return z / z.sum()

    def choose(
        self,
        options_idx: Sequence[int] | np.ndarray,
        rng: np.random.Generator,
        *,
        progress: float = 1.0,
    ) -> int | None:
        """Answer a query: the index of the chosen option, or None for "none of these"."""
        p = self.choice_probabilities(options_idx, progress=progress)
        k = int(rng.choice(len(p), p=p))
        return None if k == len(p) - 1 else k

    def rank(self, idx: Sequence[int] | np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Rank items (Plackett–Luce at T_rank); returns them worst to best, shape (len(idx),)."""
        items = np.asarray(idx, dtype=np.int64)
        keys = self.utility(items) / self.model.temperature_rank + rng.gumbel(size=items.size)
        return items[np.argsort(keys)]


@dataclass(frozen=True)
class SimPresentedSet:
    """One presented list of a simulated participant, as in the study's exploration table
    (behavior ids and session time; :meth:`SimPopulation.presented_sets` gives the learning
    view, :class:`kuri_customizer.learning.study.ExplorationSet`)."""

    pid: int
    """Participant id."""
    modality: Modality
    """The list's modality."""
    signal: Signal
    """The signal being designed."""
    explored: tuple[int, ...]
    """Behavior ids tried (D^ex)."""
    ignored: tuple[int, ...]
    """Behavior ids shown and not tried (D^ig)."""
    kind: str = "search"
    """``search`` (a result list of ≤ 100) or ``query`` (3 options)."""
    time: float = 0.0
    """Seconds since the start of the participant's session."""


@dataclass(frozen=True)
class SimQueryAnswer:
    """An answered 3-option query of a simulated participant."""

    pid: int
    signal: Signal
    modality: Modality
    options: tuple[int, ...]
    """Behavior ids offered."""
    choice: int | None
    """Index into ``options``; None = "none of these"."""
    time: float = 0.0


@dataclass
class SimPopulation:
    """A simulated population's people and the records they produced."""

    users: list[SimulatedUser]
    sets: list[SimPresentedSet] = field(default_factory=list)
    queries: list[SimQueryAnswer] = field(default_factory=list)

    def presented_sets(self, *, collection: str = BUILTIN) -> list[ExplorationSet]:
        """The sets as ``learning.study.ExplorationSet`` (user ``sim:PID``), in ``self.sets`` order.

        Their timestamps are :meth:`times` (same order); ``line`` is the set's index.
        """

        return [
            ExplorationSet(
                user=f"sim:{s.pid}",
                signal=s.signal,
                modality=s.modality,
                explored=tuple(BehaviorRef(collection, s.modality, i) for i in s.explored),
                ignored=tuple(BehaviorRef(collection, s.modality, i) for i in s.ignored),
                kind=s.kind,
                line=k,
            )
            for k, s in enumerate(self.sets)
        ]

    def times(self) -> np.ndarray:
        """Timestamp (seconds into the user's session) of each set, shape (len(sets),)."""
        return np.array([s.time for s in self.sets], dtype=np.float64)


def _shown_list(
    A: np.ndarray, rng: np.random.Generator, *, list_size: int, filtered: float
) -> np.ndarray:
    """A search result: items sharing a random attribute (a tag filter), else a random page."""
    n = len(A)
    if rng.random() < filtered:
        col = int(rng.integers(A.shape[1]))
        hits = np.flatnonzero(A[:, col] > (0.5 if A[:, col].max() <= 1.0 else 1.0))
        if hits.size >= 3:
            return rng.permutation(hits)[:list_size]
    return rng.choice(n, size=min(list_size, n), replace=False)


def simulate_population(
    attributes: np.ndarray,
    ids: Sequence[int],
    modality: Modality,
    *,
    model: PopulationModel,
    n_users: int,
    seed: int,
    signals: Sequence[Signal] = SIGNALS,
    searches_per_signal: int = 4,
    queries_per_signal: int = 4,
    list_size: int = 100,
    filtered: float = 0.6,
    first_pid: int = 1,
) -> SimPopulation:
    """Simulate designers exploring the library, like study 1.

    Each user designs every signal in ``signals``: per signal, ``searches_per_signal`` result
    lists (a tag-like filter on one attribute with probability ``filtered``, else a random page;
    ≤ ``list_size``) from which they try a few, and ``queries_per_signal`` 3-option queries
    (logged both as answers and, like the study's table, as 3-item presented sets whose explored
    item is the chosen one). Sets carry increasing timestamps; the user's drift follows them.

    Args:
        attributes: A, shape (N, a).
        ids: behavior id of each row of A, length N.
        modality: recorded on every set.
        model: the population's world (share it with the evaluation population).
        n_users: number of designers.
        seed: this population's seed (use another one for the evaluation population).

    Returns:
        The users (one per (pid, signal): ``users[k].pid``, ``.signal``) and their records.
    """
    A = np.asarray(attributes, dtype=np.float64)
    id_arr = np.asarray(ids, dtype=np.int64)
    if len(id_arr) != len(A):
        raise KuriError(f"simulate_population: {len(id_arr)} ids for {len(A)} attribute rows")
    rng = np.random.default_rng(seed)
    pop = SimPopulation(users=[])
    steps = searches_per_signal + queries_per_signal
    for u in range(n_users):
        pid = first_pid + u
        clock = 0.0
        for signal in signals:
            user = SimulatedUser(A, signal=signal, rng=rng, model=model, pid=pid)
            pop.users.append(user)
            kinds = ["search"] * searches_per_signal + ["query"] * queries_per_signal
            rng.shuffle(kinds)
            for step, kind in enumerate(kinds):
                progress = step / max(steps - 1, 1)
                clock += float(rng.exponential(30.0))
                if kind == "search":
                    shown = _shown_list(A, rng, list_size=list_size, filtered=filtered)
                    tried = user.explore(shown, rng, progress=progress)
                    rest = np.setdiff1d(shown, tried, assume_unique=True)
                    pop.sets.append(
                        SimPresentedSet(
                            pid,
                            modality,
                            signal,
                            tuple(int(x) for x in id_arr[tried]),
                            tuple(int(x) for x in id_arr[rest]),
                            "search",
                            clock,
                        )
                    )
                else:
                    opts = rng.choice(len(A), size=3, replace=False)
                    choice = user.choose(opts, rng, progress=progress)
                    opt_ids = tuple(int(x) for x in id_arr[opts])
                    pop.queries.append(
                        SimQueryAnswer(pid, signal, modality, opt_ids, choice, clock)
                    )
                    if choice is not None:
                        rest_ids = tuple(x for i, x in enumerate(opt_ids) if i != choice)
                        pop.sets.append(
                            SimPresentedSet(
                                pid, modality, signal, (opt_ids[choice],), rest_ids, "query", clock
                            )
                        )
    return pop


@dataclass(frozen=True)
class SimRanking:
    """One simulated study-2 participant: 10 trials of 5 items and the favorite."""

    user: SimulatedUser
    trials: tuple[tuple[int, ...], ...]
    """Per trial, row indices of A worst to best (10 trials × 5)."""
    favorite: int
    """Best item of the last trial (row index)."""


def simulate_rankings(
    users: Sequence[SimulatedUser], *, n_items: int, seed: int, trials: int = 10, per_trial: int = 5
) -> list[SimRanking]:
    """Study 2's protocol for simulated people (items as row indices of A).

    Trials 0–3 and 5–8 rank ``per_trial`` random items; trial 4 re-ranks the winners of 0–3
    plus one new item; trial 9 re-ranks the winners of 5–8 and of trial 4 (the study's
    "super rankings"). The favorite is the best item of trial 9.
    """
    if trials != 10 or per_trial != 5:
        raise KuriError("simulate_rankings: the study protocol is 10 trials of 5 items")
    rng = np.random.default_rng(seed)
    out: list[SimRanking] = []
    for user in users:
        done: list[np.ndarray] = []
        for t in range(trials):
            if t in (4, 9):
                src = done[:4] if t == 4 else [*done[5:9], done[4]]
                winners = np.unique([d[-1] for d in src])
                extra = rng.choice(
                    np.setdiff1d(np.arange(n_items), winners),
                    size=per_trial - winners.size,
                    replace=False,
                )
                items = rng.permutation(np.concatenate([winners, extra]))
            else:
                items = rng.choice(n_items, size=per_trial, replace=False)
            done.append(user.rank(items, rng))
        out.append(
            SimRanking(user, tuple(tuple(int(x) for x in d) for d in done), int(done[9][-1]))
        )
    return out
