"""Find-rank: where a person's final behavior lands in the suggestion ordering of the whole modality.

    data = study_find_data(lib, table, study_dir, Modality.KINETIC)      # evaluation/find_data.py
    data = simulated_find_data(lib, table, Modality.VISUAL)               # known-truth users
    result = run_find(data, FindSettings(), lib=lib, cache_dir=cache)
    write_find_report(result, out_dir)                                    # evaluation/find_report.py

For each person × signal with a finalized behavior f of the modality:

- **Population** models (CLEA and the new variants) are trained without that person: the
  people are split into grouped folds (default 6 folds, seeded), and each fold's people are
  evaluated with models trained on the other folds' presented sets only. Methods that need no
  fitting on explorations (tags, text, ae / vae on the library) are not refit.
- **Evidence** is defined by exclusion (the study's table has no timestamps): the person's
  presented search lists for the signal that do **not** contain f (their explored items as
  tries) and their 3-option answers for the signal whose options do not contain f. k = 0
  (priors only), and k = 1, 3, 10 pieces drawn at random (seeded, ``draws`` draws averaged)
  where the person had that many, and ``all``.
- The evidence goes through the app's path: a temporary real :class:`~kuri_customizer.store.Store`
  holds the person's evidence as one user's events and every *other* person's finals as other
  users' final signals; :func:`make_suggester` builds the app's
  :class:`~kuri_customizer.learning.preference.suggest.Suggester` over the method's features, and
  :meth:`~kuri_customizer.learning.preference.suggest.Suggester.ranking` gives the whole ordering.
- **Find-rank** = the mid-rank of f over ties among the allowed items (1 = first); items the
  suggester does not allow (tried, rejected) come after every allowed one.

``id`` (library order) and ``random`` (a seeded permutation per case) are orderings with no
suggester: what a list without a model shows.
"""

from __future__ import annotations

import hashlib
import io
import json
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation.features import TrainSettings, learned_features
from kuri_customizer.evaluation.find_data import FindCase, FindData, Piece
from kuri_customizer.learning.features.data import index_sets, split_by_user
from kuri_customizer.learning.features.inputs import InputTable
from kuri_customizer.learning.features.listwise import ListwiseConfig, train_listwise
from kuri_customizer.learning.features.tagfeatures import (
    balanced,
    random_projection,
    tag_embeddings,
)
from kuri_customizer.learning.features.textmodel import text_embeddings
from kuri_customizer.learning.preference.priors import SignalPrior
from kuri_customizer.names import BehaviorRef, Modality, Signal
from kuri_customizer.paths import atomic_write_bytes
from kuri_customizer.store import Store

if TYPE_CHECKING:
    from kuri_customizer.learning.preference.suggest import Suggester
    from kuri_customizer.library.protocols import LibraryReader
    from kuri_customizer.store.protocols import EventLog, EventReads

ORDERINGS = ("id", "random")
"""Baselines with no suggester: library order and a seeded random order."""
FIXED = ("tags", "text", "ae", "vae", "default", "fresh", "default+text", "tags+text", "ae+text",
         "fresh+text")  # fmt: skip
"""Feature methods that are not refit per fold (``default`` = [ae | tags], the app's kinetic
features until 2026-12-22 and still its visual and auditory ones; ``tags+text`` = the app's
kinetic features now (:mod:`kuri_customizer.learning.features.textfeatures`);
``fresh`` = ``default``'s features as a fresh install sees them: no other users' finals;
``X+text`` = X's blocks and the ``text`` block side by side, each balanced, so each block
contributes comparably: ``default+text`` = [ae | tags | text]; ``fresh+text`` = the
``tags+text`` features as a fresh install sees them)."""
FRESH = ("fresh", "fresh+text")
"""The methods replayed as a fresh install: the replayed person is the store's only user."""
FOLDED = ("clea", "clea+ae", "clea+vae", "nce", "nce+tags", "nce-sig", "nce-sig+tags")
"""Feature methods trained on the population per fold (the paper's CLEA variants and the
listwise variants of :mod:`kuri_customizer.learning.features.listwise`)."""
ORACLE = ("oracle",)
"""Simulated populations only: the true attributes."""
FIND_METHODS = ORDERINGS + FIXED + FOLDED + ORACLE
DEFAULT_KS: tuple[int | str, ...] = (0, 1, 3, 10, "all")


@dataclass(frozen=True)
class FindSettings:
    """Every setting of a find-rank run (recorded with the results)."""

    methods: tuple[str, ...] = tuple(m for m in FIND_METHODS if m != "oracle")
    ks: tuple[int | str, ...] = DEFAULT_KS
    draws: int = 3
    """Seeded random draws of k pieces per case (averaged)."""
    folds: int = 6
    dim: int = 16
    """Feature size of the learned methods (the app's d)."""
    text_dim: int = 32
    """Projection of the 384-d text embedding."""
    epochs: int = 100
    """Max epochs of the population (per-fold) methods."""
    patience: int = 30
    recon_epochs: int = 8
    """ae / vae epochs (the app's default kinetic autoencoder: 8)."""
    n_particles: int = 768
    seed: int = 0
    prior: bool = True
    """Give the suggester the app's signal-semantics prior (False: today's before-prior)."""
    max_cases: int | None = None
    quick: bool = False

    def to_json(self) -> dict[str, Any]:
        """Plain dict."""
        return asdict(self)


def quick_find_settings() -> FindSettings:
    """The ``--quick`` smoke run: few methods, small budgets."""
    return FindSettings(
        methods=("id", "random", "tags", "ae", "default", "clea", "nce"),
        ks=(0, 1, 3),
        draws=1,
        folds=3,
        epochs=3,
        patience=2,
        recon_epochs=1,
        n_particles=128,
        max_cases=12,
        quick=True,
    )


@dataclass
class FindResult:
    """Rows of one (population, modality) run."""

    population: str
    modality: Modality
    settings: FindSettings
    rows: list[dict[str, Any]] = field(default_factory=list)
    """One per method × case × k × draw: rank, n, shown, basis…"""
    training: list[dict[str, Any]] = field(default_factory=list)
    """One per trained model: method, fold, held-out people, CPU s, val acc."""
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    cpu_seconds: float = 0.0


# ------------------------------------------------------------------------------ ranks
def mid_rank(scores: np.ndarray, allowed: np.ndarray, target: int) -> float:
    """The rank (1 = first) of row ``target`` when sorting by ``scores``, higher first.

    Ties share their mid-rank (a model that scores everything equal puts every item in the
    middle, not in id order). Rows not ``allowed`` come after every allowed row (their own
    order the same way).
    """
    s = np.asarray(scores, dtype=np.float64)
    ok = np.asarray(allowed, dtype=bool)
    st = s[target]
    group = ok if ok[target] else ~ok
    offset = 0.0 if ok[target] else float(ok.sum())
    above = float(np.sum(group & (s > st)))
    ties = float(np.sum(group & (s == st))) - 1.0
    return offset + above + 1.0 + 0.5 * ties


# ---------------------------------------------------------------------------- datasets
def fold_training_sets(data: FindData, fold: int) -> list[Any]:
    """The presented sets a fold's models train on: everyone's outside ``fold``."""
    return [s for s in data.sets if data.folds.get(s.user, -1) != fold]


# ---------------------------------------------------------------------------- features
Features = dict[Signal | None, np.ndarray]
"""A method's features: one matrix for every signal (key None) or one per signal."""


def _key(*parts: object) -> str:
    return hashlib.sha256(json.dumps([str(p) for p in parts]).encode()).hexdigest()[:20]


class FeatureCache:
    """Feature matrices on disk (``DIR/<key>.npz``), so reruns skip training."""

    def __init__(self, root: Path | None) -> None:
        self.root = None if root is None else Path(root)

    def get(self, key: str) -> tuple[Features, dict[str, Any]] | None:
        if self.root is None:
            return None
        p = self.root / f"{key}.npz"
        if not p.is_file():
            return None
        with np.load(p, allow_pickle=False) as z:
            feats: Features = {
                (None if k == "all" else Signal(k)): z[k] for k in z.files if k != "_info"
            }
            info = json.loads(str(z["_info"]))
        return feats, info

    def put(self, key: str, feats: Features, info: dict[str, Any]) -> None:
        if self.root is None:
            return

        self.root.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        arrays = {("all" if k is None else k.value): v for k, v in feats.items()}
        np.savez(buf, _info=np.array(json.dumps(info)), **arrays)  # type: ignore[arg-type]
        atomic_write_bytes(self.root / f"{key}.npz", buf.getvalue())


def _train_settings(s: FindSettings) -> Any:
    return TrainSettings(
        epochs=s.epochs, recon_epochs=s.recon_epochs, patience=s.patience, max_seconds=None,
        seed=s.seed,
    )  # fmt: skip


def _indexed(data: FindData, sets: Sequence[Any], seed: int) -> tuple[list, list]:

    table = InputTable(data.modality, tuple(data.refs), data.x)

    return tuple(split_by_user(index_sets(sets, table).sets, val_fraction=0.25, seed=seed)[:2])  # type: ignore[return-value]


def method_features(
    data: FindData,
    method: str,
    fold: int | None,
    s: FindSettings,
    *,
    lib: LibraryReader,
    cache: FeatureCache,
    memo: dict[str, Any],
) -> tuple[Features, dict[str, Any]]:
    """One method's features for one fold's people (``fold`` ignored by the FIXED methods)."""

    if method == "tags":
        tag_refs, tag = tag_embeddings(lib, data.modality)
        row = {r: i for i, r in enumerate(tag_refs)}
        return {None: np.asarray(tag, dtype=np.float64)[[row[r] for r in data.refs]]}, {}
    if method == "text":
        if "text" not in memo:
            memo["text"] = text_embeddings(data.texts)
        return {None: random_projection(memo["text"], s.text_dim, seed=s.text_dim)}, {}
    if method == "oracle":
        if data.attributes is None:
            raise KuriError("oracle features exist only for simulated populations")
        return {None: np.asarray(data.attributes, dtype=np.float64)}, {}
    if method in FRESH:
        same = "default" if method == "fresh" else "tags+text"
        return method_features(data, same, None, s, lib=lib, cache=cache, memo=memo)
    if method == "default":
        ae, _ = method_features(data, "ae", None, s, lib=lib, cache=cache, memo=memo)
        tags, _ = method_features(data, "tags", None, s, lib=lib, cache=cache, memo=memo)
        return {None: np.hstack([balanced(ae[None]), balanced(tags[None])])}, {}
    if method.endswith("+text"):
        parts = ["ae", "tags"] if method == "default+text" else [method[: -len("+text")]]
        blocks = [method_features(data, p, None, s, lib=lib, cache=cache, memo=memo)[0][None]
                  for p in [*parts, "text"]]  # fmt: skip
        return {None: np.hstack([balanced(b) for b in blocks])}, {}
    if method.endswith("+tags"):
        base, info = method_features(data, method[: -len("+tags")], fold, s, lib=lib, cache=cache,
                                     memo=memo)  # fmt: skip
        tags, _ = method_features(data, "tags", None, s, lib=lib, cache=cache, memo=memo)
        return {k: np.hstack([balanced(v), balanced(tags[None])]) for k, v in base.items()}, info
    if method in ("nce", "nce-sig"):  # one training gives both
        both, info = method_features(data, "nce-train", fold, s, lib=lib, cache=cache, memo=memo)
        if method == "nce":
            return {None: both[None]}, info
        return {k: v for k, v in both.items() if k is not None}, info
    if method == "nce-train":
        method = "nce"
    folded = method in FOLDED
    train_people = sorted(
        p for p, f in data.folds.items() if not folded or f != fold
    )  # who trained it
    sets = fold_training_sets(data, fold) if folded and fold is not None else []
    key = _key(
        "find-v1", data.population, data.modality.value, method, s.dim, s.epochs, s.patience,
        s.recon_epochs, s.seed, train_people if folded else "-", len(data.refs),
        str(data.refs[0]) if data.refs else "", str(data.refs[-1]) if data.refs else "",
        float(np.asarray(data.x[:50], dtype=np.float64).sum()),
    )  # fmt: skip
    mk = f"{method}:{key}"
    if mk in memo:
        return memo[mk]
    hit = cache.get(key)
    if hit is not None:
        memo[mk] = hit
        return hit
    import torch

    c0, w0 = time.process_time(), time.perf_counter()
    if method in ("ae", "vae", "random-net"):
        F, info = learned_features(data.modality, data.x, [], [],
                                   method="random" if method == "random-net" else method,
                                   dim=s.dim, settings=_train_settings(s))  # fmt: skip
        feats: Features = {None: F}
    elif method in ("clea", "clea+ae", "clea+vae"):
        train, val = _indexed(data, sets, s.seed)
        F, info = learned_features(data.modality, data.x, train, val, method=method, dim=s.dim,
                                   settings=_train_settings(s))  # fmt: skip
        feats = {None: F}
    elif method == "nce":
        cfg = ListwiseConfig(
            modality=data.modality, dim=s.dim, epochs=s.epochs, patience=s.patience,
            seed=s.seed, signal_feature=True,
        )  # fmt: skip
        out = train_listwise(cfg, data.x, data.refs, sets)
        feats = dict(out.features)  # None: Φ; per signal: [Φ̂ | w·Φ̂·q̂_s] (nce-sig)
        info = out.info
    else:
        raise KuriError(f"--methods: unknown method {method!r}")
    info = {
        **info,
        "cpu_seconds": round(time.process_time() - c0, 2),
        "wall_seconds": round(time.perf_counter() - w0, 2),
        "train_people": train_people if folded else ["(library)"],
        "torch_threads": torch.get_num_threads(),
    }
    cache.put(key, feats, info)
    memo[mk] = (feats, info)
    return feats, info


# ------------------------------------------------------------------------------ replay
def make_suggester(
    store: EventReads,
    features: Any,
    *,
    user: str,
    seed: int,
    n_particles: int,
    prior: Any = None,
) -> Suggester:
    """The app's suggester for one replayed person (the one place find-rank builds it, so an
    option of the app's suggester is passed here for every method): the app's signal prior
    when ``prior`` is given (see :func:`find_prior`)."""
    from kuri_customizer.learning.preference.suggest import Suggester

    return Suggester(store, features, user=user, seed=seed, n_particles=n_particles, prior=prior)


def find_prior(data_dir: Path | None, lib: LibraryReader, s: FindSettings) -> Any:
    """The app's signal-semantics prior (:class:`~kuri_customizer.learning.preference.priors.SignalPrior`)
    with the study designers' finals left out — the held-out designer's own final would be
    among them; the other designers' finals reach the suggester as other users' finals."""
    if not s.prior or data_dir is None:
        return None

    return SignalPrior(data_dir, lib, designers=False)


def evidence_draws(
    case: FindCase, ks: Sequence[int | str], draws: int, *, seed: int
) -> list[tuple[str, int, tuple[Piece, ...]]]:
    """(k label, draw, pieces) for each k the case has enough evidence for (seeded)."""
    out: list[tuple[str, int, tuple[Piece, ...]]] = []
    n = len(case.pieces)
    h = int(hashlib.sha256(f"{case.user}|{case.signal.value}".encode()).hexdigest()[:8], 16)
    for k in ks:
        if k == "all":
            if n:
                out.append(("all", 0, case.pieces))
            continue
        k = int(k)
        if k == 0:
            out.append(("0", 0, ()))
            continue
        if n < k:
            continue
        reps = 1 if n == k else draws
        for d in range(reps):
            rng = np.random.default_rng([seed, h, k, d])
            pick = np.sort(rng.choice(n, size=k, replace=False))
            out.append((str(k), d, tuple(case.pieces[int(i)] for i in pick)))
    return out


def log_pieces(
    store: EventLog, user: str, signal: Signal, modality: Modality, pieces: Sequence[Piece]
) -> None:
    """Log the evidence as the app would: a list shown and tried, or a quick choice answered."""
    for p in pieces:
        if p.kind == "try":
            ps = store.log_presented(user, signal, modality, p.options, context="search")
            for r in p.explored:
                store.log_try(user, ps, r)
        else:
            ps = store.log_presented(user, signal, modality, p.options, context="query")
            store.log_query_answer(user, signal, modality, p.options, p.choice, presented_id=ps)


class _OwnOnly:
    """The store as a fresh install sees it: the replayed person is its only user (no other
    users' finals reach the suggester)."""

    def __init__(self, store: EventReads, user: str) -> None:
        self._store, self._user = store, user

    def __getattr__(self, name: str) -> Any:
        return getattr(self._store, name)

    def list_users(self) -> list[Any]:
        return [u for u in self._store.list_users() if u.name == self._user]


def _provider(refs: list[BehaviorRef], feats: Features) -> Callable[[Modality, Signal], Any]:
    def provide(modality: Modality, signal: Signal) -> tuple[list[BehaviorRef], np.ndarray]:
        return refs, feats.get(signal, feats.get(None))  # type: ignore[return-value]

    return provide


def run_find(
    data: FindData,
    s: FindSettings,
    *,
    lib: LibraryReader,
    cache_dir: Path | None = None,
    progress: Callable[[str], None] | None = None,
    data_dir: Path | None = None,
) -> FindResult:
    """Replay every case through the app's suggester for every method (with the app's signal
    prior when ``data_dir`` is given and ``s.prior``)."""

    say = progress or (lambda _m: None)
    c0, w0 = time.process_time(), time.perf_counter()
    res = FindResult(data.population, data.modality, s, notes=list(data.notes))
    cache = FeatureCache(cache_dir)
    memo: dict[str, Any] = {}
    cases = data.cases[: s.max_cases] if s.max_cases else data.cases
    methods = [m for m in s.methods if m != "oracle" or data.attributes is not None]
    feats_of: dict[tuple[str, int | None], Features] = {}
    skip: set[str] = set()
    folds_needed = sorted({data.folds.get(c.user, 0) for c in cases})
    for m in methods:
        if m in ORDERINGS:
            continue
        for fold in folds_needed if m in FOLDED else [None]:
            try:
                f, info = method_features(data, m, fold, s, lib=lib, cache=cache, memo=memo)
            except KuriError as exc:
                res.notes.append(f"{m}: skipped ({exc})")
                skip.add(m)
                break
            feats_of[(m, fold)] = f
            if info and not m.endswith("+tags") and m != "nce-sig":  # derived: same training
                res.training.append({**{k: v for k, v in info.items() if k not in ("config", "history")},
                                     "method": m, "fold": fold})  # fmt: skip
            say(f"{data.population}/{data.modality.value}: {m} fold {fold} ready")
    methods = [m for m in methods if m not in skip]
    index = {r: i for i, r in enumerate(data.refs)}
    n = len(data.refs)
    by_user: dict[str, list[FindCase]] = {}
    for c in cases:
        by_user.setdefault(c.user, []).append(c)
    prior = find_prior(data_dir, lib, s)
    with tempfile.TemporaryDirectory(prefix="kuri-find-") as tmp:
        for u_i, (user, ucases) in enumerate(by_user.items()):
            fold = data.folds.get(user, 0)
            store = Store.open(Path(tmp) / f"p{u_i}")
            try:
                for other, per in data.finals.items():
                    if other == user:
                        continue
                    for sig, ref in per.items():
                        store.finalize(other, sig, data.modality, ref)
                for c in ucases:
                    target = index[c.target]
                    for k, d, pieces in evidence_draws(c, s.ks, s.draws, seed=s.seed):
                        name = f"find:{c.signal.value}:k{k}:d{d}"
                        log_pieces(store, name, c.signal, c.modality, pieces)
                        base = {"population": data.population, "modality": data.modality.value,
                                "user": user, "signal": c.signal.value, "k": k, "draw": d,
                                "n_items": n, "shown": c.shown, "n_pool": len(c.pieces),
                                "fold": fold}  # fmt: skip
                        for m in methods:
                            if m == "id":
                                rank, basis = float(target + 1), "id"
                            elif m == "random":
                                h = int(_key(user, c.signal.value, k, d)[:8], 16)
                                perm = np.random.default_rng([s.seed, h]).permutation(n)
                                rank, basis = float(np.flatnonzero(perm == target)[0] + 1), "random"
                            else:
                                f = feats_of[(m, fold if (m, fold) in feats_of else None)]
                                seen = _OwnOnly(store, name) if m in FRESH else store
                                sug = make_suggester(seen, _provider(data.refs, f), user=name,
                                                     seed=s.seed, n_particles=s.n_particles,
                                                     prior=prior)  # fmt: skip
                                refs, scores, allowed, basis = sug.ranking(c.signal, c.modality)
                                assert refs[target] == c.target
                                rank = mid_rank(scores, allowed, target)
                            res.rows.append({**base, "method": m, "rank": rank, "basis": basis})
                say(
                    f"{data.population}/{data.modality.value}: {user} done ({u_i + 1}/{len(by_user)})"
                )
            finally:
                store.close()
    most = max((len(c.pieces) for c in cases), default=0)
    for want in s.ks:
        if want not in ("all", 0, "0") and not any(str(r["k"]) == str(want) for r in res.rows):
            res.notes.append(f"k = {want}: no case has {want} pieces of evidence (the most is "
                             f"{most}: search lists and quick-choice answers without f together)")  # fmt: skip
    res.seconds = time.perf_counter() - w0
    res.cpu_seconds = time.process_time() - c0
    return res
