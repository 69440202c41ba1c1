"""The experiment runner behind ``kuri-customizer evaluate``.

    settings = EvalSettings(populations=("study",), modalities=(Modality.KINETIC,))
    results = run_evaluation(settings, data_dir=home, study_dir=Path("../shared/clea-study"))
    write_report(results, out_dir)        # kuri_customizer.evaluation.report

For each (population, modality) and protocol it trains every learned method at every d on the
designers' presented sets, builds the baselines, and scores every evaluation participant.

- ``default`` (:mod:`kuri_customizer.evaluation.protocol`): completeness at the largest d (128
  in the paper), alignment AUC at every d, explainability, noise robustness at d = 8, and on
  timestamped data (simulated, exported) time-weighted training of ``clea`` at the smallest d;
  pairs containing the favorite are not training evidence.
- ``authors-code`` (:mod:`kuri_customizer.evaluation.authors_code`): the published pipeline's
  choices (its kinetic encoder, 10,000 fixed samples, β = 1, raw features, the favorite kept,
  70 replayed pairs, cos of the posterior mean cut at its peak).

Training budgets are epochs (load-independent); a learned method that kept its untrained state
or took fewer than ``train.min_steps`` steps is flagged (``training[...]["flag"]``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer.errors import KuriError, NotFoundError
from kuri_customizer.evaluation import datasets, protocol
from kuri_customizer.evaluation.datasets import Dataset
from kuri_customizer.evaluation.features import (
    LEARNED,
    TrainSettings,
    learned_features,
    subset_inputs,
    tag_method_features,
)
from kuri_customizer.evaluation.metrics import time_weights
from kuri_customizer.learning.features.tagfeatures import random_projection
from kuri_customizer.learning.features.textmodel import text_embeddings
from kuri_customizer.learning.study import DEFAULT_COLLECTIONS
from kuri_customizer.library import open_library
from kuri_customizer.library.build import write_records
from kuri_customizer.names import BUILTIN, Modality

if TYPE_CHECKING:
    from kuri_customizer.library.catalog import Library
    from kuri_customizer.library.protocols import LibraryReader

NOISE_EPS = (0.0, 0.01, 0.05, 0.1, 0.2, 0.3)


@dataclass(frozen=True)
class EvalSettings:
    """Every setting of an evaluation run (written next to the results)."""

    populations: tuple[str, ...] = ("study", "simulated")
    """``study`` (real data, or a ``study export`` folder) and/or ``simulated``."""
    modalities: tuple[Modality, ...] = (Modality.KINETIC, Modality.VISUAL, Modality.AUDITORY)
    methods: tuple[str, ...] = (*LEARNED, "tags", "text")
    """Learned methods and baselines (``oracle`` is added for simulated populations)."""
    dims: tuple[int, ...] = (8, 16, 32, 64, 128)
    seeds: int = 3
    """Seeded 70/30 splits (and query orders) per participant."""
    n_queries: int = 100
    n_particles: int = 768
    """Particles of the linear reward's posterior (waste-free SMC: 128 chains of 6)."""
    noise_eps: tuple[float, ...] = NOISE_EPS
    noise_dim: int = 8
    noise_seeds: int = 2
    time_weighting: bool = True
    train: TrainSettings = field(default_factory=TrainSettings)
    sim_designers: int = 24
    sim_participants: int = 14
    sim_items: int | None = None
    """Use a seeded subset of this many builtin items per modality (None = all)."""
    max_participants: int | None = None
    neural_epochs: int = 60
    quick: bool = False
    protocols: tuple[str, ...] = ("default",)
    """``default`` and/or ``authors-code`` (see the module docstring)."""

    def to_json(self) -> dict[str, Any]:
        """Plain dict (enums as values)."""
        d = asdict(self)
        d["modalities"] = [m.value for m in self.modalities]
        return d


PROTOCOLS = ("default", "authors-code")


def quick_settings(**overrides: Any) -> EvalSettings:
    """The ``--quick`` run: simulated kinetic, small population, d = 8 and 16, few epochs."""
    base = dict(
        populations=("simulated",), modalities=(Modality.KINETIC,),
        methods=("random", "ae", "clea", "tags"), dims=(8, 16), seeds=1, n_queries=30,
        n_particles=256, noise_eps=(0.0, 0.1, 0.3), noise_seeds=1,
        train=TrainSettings(epochs=6, recon_epochs=1, patience=3, min_steps=5),
        sim_designers=8, sim_participants=5, sim_items=400, neural_epochs=20, quick=True,
    )  # fmt: skip
    base.update(overrides)
    return EvalSettings(**base)  # type: ignore[arg-type]


@dataclass
class ModalityResult:
    """Numbers of one (population, modality)."""

    population: str
    modality: Modality
    rows: list[dict[str, Any]] = field(default_factory=list)
    """Long format: method, dim, pid, metric, value (one participant's seed-mean)."""
    curves: list[dict[str, Any]] = field(default_factory=list)
    """method, dim, variant, query, alignment (mean over participants), sem."""
    noise: list[dict[str, Any]] = field(default_factory=list)
    """method, eps, pid, final_alignment."""
    training: list[dict[str, Any]] = field(default_factory=list)
    """method, dim, and the training record."""
    weighting: list[dict[str, Any]] = field(default_factory=list)
    """method, dim, pid, auc_unweighted, auc_weighted."""
    notes: list[str] = field(default_factory=list)
    completeness_dim: int = 128
    favorite_pairs: dict[str, dict[str, float]] = field(default_factory=dict)
    """pid → favorite pairs ``removed`` from the training evidence (mean over seeds) and
    ``with_favorite`` among all its pairs (default protocol)."""
    protocol: str = "default"
    """``default`` or ``authors-code``."""

    def flags(self) -> dict[tuple[str, int], str]:
        """(method, dim) → why its features are not a trained encoder's (flagged only)."""
        return {(t["method"], int(t["dim"])): t["flag"] for t in self.training if t.get("flag")}


@dataclass
class EvalResults:
    """A whole run."""

    settings: EvalSettings
    parts: list[ModalityResult] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    """What was not evaluated, and why."""
    seconds: float = 0.0
    """Wall time of the run (a merge: first start to last end; NaN when unknown)."""
    cpu_seconds: float = 0.0
    """CPU time of the run's process (a merge: the sum of its runs)."""
    started: float | None = None
    """Unix time the run started (None: unknown, e.g. an older run)."""
    finished: float | None = None
    """Unix time it finished."""
    merged_from: list[dict[str, Any]] = field(default_factory=list)
    """For a merge: each run's folder, wall and CPU seconds."""


class _Bar:
    """A tqdm bar over the run's units of work (stderr)."""

    def __init__(self, total: int, *, enabled: bool) -> None:
        from tqdm import tqdm

        self._bar = tqdm(
            total=total, desc="evaluate", unit="step", disable=not enabled, dynamic_ncols=True
        )

    def step(self, label: str, n: int = 1) -> None:
        self._bar.set_postfix_str(label[:50], refresh=False)
        self._bar.update(n)

    def retotal(self, delta: int) -> None:
        """Correct the total once a dataset's true size is known."""
        if delta:
            self._bar.total = max(int(self._bar.n), int(self._bar.total or 0) + delta)
            self._bar.refresh()

    def close(self) -> None:
        self._bar.close()


def _neural_fitter(epochs: int) -> protocol.RewardFitter:
    def fit(F: np.ndarray, pairs: np.ndarray, seed: int) -> np.ndarray:
        from kuri_customizer.learning.preference.rewards.evidence import PreferenceEvidence
        from kuri_customizer.learning.preference.rewards.neural import NeuralReward

        model = NeuralReward(F.shape[1], seed=seed, n_members=1, bootstrap=False, epochs=epochs)
        model.fit([PreferenceEvidence(F[w], F[lo]) for lo, w in pairs])
        return model.expected_reward(F)

    return fit


def _method_features(
    ds: Dataset, method: str, dim: int, s: EvalSettings, cache: dict[str, np.ndarray],
    *, weights: Sequence[float] | np.ndarray | None = None, protocol_name: str = "default",
) -> tuple[np.ndarray, dict[str, Any]]:  # fmt: skip
    if method in LEARNED:
        net = None
        if protocol_name == "authors-code":
            from kuri_customizer.evaluation.authors_code import authors_net

            net = authors_net(ds.modality, dim, method, seed=s.train.seed)
        return learned_features(ds.modality, ds.x, ds.train_sets, ds.val_sets, method=method, dim=dim,
                                settings=s.train, weights=weights, net=net)  # fmt: skip
    if method == "tags":
        return tag_method_features(ds.tags, dim, seed=dim), {}
    if method == "text":
        if "text" not in cache:
            cache["text"] = text_embeddings(ds.texts)
        return random_projection(cache["text"], dim, seed=dim), {}
    if method == "oracle":
        if ds.attributes is None:
            raise KuriError("oracle features exist only for simulated populations")
        return random_projection(ds.attributes, dim, seed=dim), {}
    raise KuriError(f"--methods: unknown method {method!r}")


def _methods_for(ds: Dataset, s: EvalSettings) -> list[str]:
    """The methods a dataset is evaluated with (``oracle`` added for simulated populations)."""
    return list(s.methods) + (
        ["oracle"] if ds.attributes is not None and "oracle" not in s.methods else []
    )


def dataset_units(ds: Dataset, s: EvalSettings, protocol_name: str = "default") -> int:
    """Progress-bar units of :func:`evaluate_dataset`: per (method, d) one for the features and
    one per participant, plus 2 for time weighting when it runs."""
    n = min(len(ds.participants), s.max_participants or len(ds.participants))
    units = len(_methods_for(ds, s)) * len(s.dims) * (n + 1)
    if _weighting_runs(ds, s, protocol_name):
        units += 2
    return units


def _weighting_runs(ds: Dataset, s: EvalSettings, protocol_name: str) -> bool:
    return (
        protocol_name == "default"
        and s.time_weighting
        and ds.train_times is not None
        and "clea" in s.methods
    )


METRICS = (
    "auc",
    "auc_mean",
    "final_alignment",
    "explainability",
    "explainability_centered",
    "tpa_test",
    "tpa_train",
)


def evaluate_dataset(
    ds: Dataset, s: EvalSettings, bar: _Bar | None = None, *, protocol_name: str = "default"
) -> ModalityResult:
    """Every metric of every method and d on one dataset, under one protocol."""
    from kuri_customizer.evaluation import authors_code

    if protocol_name not in PROTOCOLS:
        raise KuriError(f"--protocol: unknown {protocol_name!r}; expected one of {PROTOCOLS}")
    authors = protocol_name == "authors-code"
    res = ModalityResult(ds.population, ds.modality, notes=list(ds.notes), protocol=protocol_name)
    parts = ds.participants[: s.max_participants] if s.max_participants else ds.participants
    if not parts:
        raise KuriError(f"{ds.population}/{ds.modality.value}: no evaluation participant")
    methods = _methods_for(ds, s)
    comp_dim = 128 if 128 in s.dims else max(s.dims)
    res.completeness_dim = comp_dim
    seeds = list(range(s.seeds))
    if not authors:
        removed = {
            p.pid: np.mean([protocol.split_evidence(p, k).removed for k in seeds]) for p in parts
        }
        total = {p.pid: int((p.pairs == p.favorite).any(axis=1).sum()) for p in parts}
        res.notes.append(
            "training evidence without the pairs that contain the favorite (w_true): removed per "
            f"participant {min(removed.values()):.1f}–{max(removed.values()):.1f} of the training pairs "
            f"(mean {np.mean(list(removed.values())):.1f}; mean over the seeds' splits); of all pairs "
            f"{min(total.values())}–{max(total.values())} contain the favorite; test pairs keep them"
        )
        res.favorite_pairs = {p.pid: {"removed": float(removed[p.pid]), "with_favorite": total[p.pid]}
                              for p in parts}  # fmt: skip
    fitter = _neural_fitter(s.neural_epochs)
    cache: dict[str, np.ndarray] = {}
    samples: dict[int, np.ndarray] = {}
    for method in methods:
        for dim in s.dims:
            if method == "text" and "text_failed" in cache:
                break
            try:
                F, info = _method_features(ds, method, dim, s, cache, protocol_name=protocol_name)
            except KuriError as exc:
                res.notes.append(f"{method} d={dim}: skipped ({exc})")
                if method == "text":
                    cache["text_failed"] = np.zeros(0)
                if bar:
                    bar.step(f"{method} skipped", len(parts) + 1)
                continue
            res.training.append({"method": method, "dim": dim, **info})
            if bar:
                bar.step(f"{ds.modality.value} {method} d={dim} trained")
            curves: list[np.ndarray] = []
            curves_m: list[np.ndarray] = []
            for part in parts:
                fit = fitter if dim == comp_dim else None
                if authors:
                    if dim not in samples:
                        samples[dim] = authors_code.unit_ball(authors_code.N_SAMPLES, dim)
                    sc: Any = authors_code.score_participant(
                        F, part, seeds=seeds, fit=fit, samples=samples[dim]
                    )
                else:
                    sc = protocol.score_participant(
                        F, part, seeds=seeds, fit=fit, n_queries=s.n_queries,
                        n_particles=s.n_particles,
                    )  # fmt: skip
                for metric in METRICS:
                    v = getattr(sc, metric, float("nan"))
                    if not np.isnan(v):
                        res.rows.append({"method": method, "dim": dim, "pid": part.pid, "signal": part.signal.value,
                                         "metric": metric, "value": float(v)})  # fmt: skip
                curves.append(sc.curve)
                if not authors:
                    curves_m.append(sc.curve_mean)
                if not authors and dim == s.noise_dim and s.noise_eps:
                    for eps in s.noise_eps:
                        v = protocol.noise_final_alignment(
                            F, part, eps, seeds=list(range(s.noise_seeds)), n_queries=s.n_queries,
                            n_particles=s.n_particles,
                        )  # fmt: skip
                        res.noise.append(
                            {"method": method, "eps": eps, "pid": part.pid, "final_alignment": v}
                        )
                if bar:
                    bar.step(f"{method} d={dim} {part.pid}")
            variants = (
                (("authors-code", curves),)
                if authors
                else (("paper", curves), ("authors", curves_m))
            )
            for variant, cs in variants:
                arr = np.array(cs)
                sem = (
                    arr.std(axis=0, ddof=1) / np.sqrt(len(arr))
                    if len(arr) > 1
                    else np.zeros(arr.shape[1])
                )
                for q in range(arr.shape[1]):
                    res.curves.append({"method": method, "dim": dim, "variant": variant, "query": q,
                                       "alignment": float(arr[:, q].mean()), "sem": float(sem[q])})  # fmt: skip
    if _weighting_runs(ds, s, protocol_name):
        _time_weighting(ds, parts, s, res, bar)
    return res


def _time_weighting(ds: Dataset, parts: Sequence[protocol.EvalParticipant], s: EvalSettings,
                    res: ModalityResult, bar: _Bar | None) -> None:  # fmt: skip
    """clea at the smallest d trained with w(i) = i/N per designer vs unweighted: AUC per person."""

    assert ds.train_times is not None
    dim = min(s.dims)
    weights = np.zeros(len(ds.train_sets))
    users = np.array(ds.train_users)
    for u in set(ds.train_users):
        idx = np.flatnonzero(users == u)
        weights[idx] = time_weights(np.asarray(ds.train_times)[idx])
    F0, _ = _method_features(ds, "clea", dim, s, {})
    F1, info = _method_features(ds, "clea", dim, s, {}, weights=weights)
    res.training.append({**info, "method": "clea (time-weighted)", "dim": dim})
    for part in parts:
        a0 = protocol.score_participant(F0, part, seeds=list(range(s.seeds)), fit=None, n_queries=s.n_queries,
                                        n_particles=s.n_particles).auc  # fmt: skip
        a1 = protocol.score_participant(F1, part, seeds=list(range(s.seeds)), fit=None, n_queries=s.n_queries,
                                        n_particles=s.n_particles).auc  # fmt: skip
        res.weighting.append(
            {
                "method": "clea",
                "dim": dim,
                "pid": part.pid,
                "auc_unweighted": a0,
                "auc_weighted": a1,
            }
        )
    if bar:
        bar.step("time weighting", 2)


def _estimated_units(s: EvalSettings, population: str) -> int:
    """Units of one (population, modality, protocol) before its dataset is loaded (corrected
    with :meth:`_Bar.retotal` once it is)."""
    n = s.max_participants or (s.sim_participants if population == "simulated" else 14)
    methods = len(s.methods) + (1 if population == "simulated" and "oracle" not in s.methods else 0)
    weighting = 2 if population == "simulated" and s.time_weighting and "clea" in s.methods else 0
    return methods * len(s.dims) * (n + 1) + weighting


def run_evaluation(
    settings: EvalSettings,
    *,
    data_dir: Path,
    study_dir: Path | None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> EvalResults:
    """Build every dataset asked for and evaluate it.

    Args:
        settings: what to run.
        data_dir: the user data directory (library catalog and input caches).
        study_dir: the study folder or a ``study export`` folder (required for ``study``).
        progress: show a progress bar.
        log: receives one line per skipped or finished part.
    """
    import torch

    t0, c0 = time.perf_counter(), time.process_time()
    torch.manual_seed(settings.train.seed)
    out = EvalResults(settings, started=time.time())
    say = log or (lambda _msg: None)
    lib = open_library(data_dir, build=False, progress=False)
    _ensure_records(lib, settings.modalities, say)
    todo: list[tuple[str, Modality]] = [
        (p, m) for p in settings.populations for m in settings.modalities
    ]
    if "study" in settings.populations and study_dir is None:
        raise KuriError(
            "--population study needs --study DIR (the study's folder or a `study export` folder)"
        )
    protocols = [p for p in PROTOCOLS if p in settings.protocols]
    if not protocols or set(settings.protocols) - set(PROTOCOLS):
        raise KuriError(
            f"--protocol: expected default, authors-code or both, got {settings.protocols}"
        )
    estimate = {(p, m, pr): _estimated_units(settings, p) for p, m in todo for pr in protocols}
    bar = _Bar(sum(estimate.values()), enabled=progress)
    try:
        for population, modality in todo:
            try:
                if population == "simulated":
                    sub = _simulated_table(data_dir, lib, modality, settings.sim_items, progress)
                    ds = datasets.simulated_dataset(lib, sub, modality, seed=0, n_designers=settings.sim_designers,
                                                    n_participants=settings.sim_participants)  # fmt: skip
                else:
                    assert study_dir is not None
                    if datasets.is_export_dir(study_dir):
                        table = subset_inputs(data_dir, lib, modality, lib.refs(modality),
                                              progress=progress)  # fmt: skip
                        ds = datasets.export_dataset(lib, table, study_dir, modality)
                    else:
                        table = _study_table(data_dir, lib, modality, progress)
                        ds = datasets.study_dataset(lib, table, study_dir, modality)
            except KuriError as exc:
                msg = f"{population}/{modality.value}: skipped: {exc}"
                out.skipped.append(msg)
                say(msg)
                for pr in protocols:
                    bar.retotal(-estimate[(population, modality, pr)])
                continue
            for pr in protocols:
                bar.retotal(dataset_units(ds, settings, pr) - estimate[(population, modality, pr)])
                part = evaluate_dataset(ds, settings, bar, protocol_name=pr)
                out.parts.append(part)
                for (m, d), why in part.flags().items():
                    say(f"flagged: {population}/{modality.value} {pr} {m} d={d}: {why}")
            say(f"{population}/{modality.value}: {len(ds.participants)} participants evaluated")
    finally:
        bar.close()
    out.seconds = time.perf_counter() - t0
    out.cpu_seconds = time.process_time() - c0
    out.finished = time.time()
    return out


def _study_table(data_dir: Path, lib: LibraryReader, modality: Modality, progress: bool) -> Any:
    """Inputs of the items the study's ids resolve to (builtin kinetic, or the ``study``
    collection) — only those are computed."""

    collection = DEFAULT_COLLECTIONS[modality]
    refs = list(lib.refs(modality, collection=collection))
    if not refs:
        raise KuriError(
            f"the study's {modality.value} assets are not in the library (collection {collection!r} is "
            f"empty); import them under their study ids, e.g. `kuri-customizer library import DIR "
            f"--collection study --ids ...`"
        )
    return subset_inputs(data_dir, lib, modality, refs, progress=progress)


def _simulated_table(
    data_dir: Path, lib: LibraryReader, modality: Modality, n_items: int | None, progress: bool
) -> Any:
    """Inputs of the builtin items (all, or a seeded subset of ``n_items``) — only those."""

    refs = lib.refs(modality, collection=BUILTIN)
    if not refs:
        raise KuriError(
            f"the builtin {modality.value} library is empty; run `kuri-customizer library build`"
        )
    if n_items and n_items < len(refs):
        pick = np.sort(np.random.default_rng(0).choice(len(refs), n_items, replace=False))
        refs = [refs[i] for i in pick]
    return subset_inputs(data_dir, lib, modality, refs, progress=progress)


def _ensure_records(
    lib: Library, modalities: Sequence[Modality], say: Callable[[str], None]
) -> None:
    """Write the builtin catalog records of ``modalities`` when missing or stale (no thumbnails:
    the evaluation needs none)."""

    for m in modalities:
        try:
            source = lib.source(m)
        except NotFoundError as exc:
            say(f"builtin {m.value}: {exc}")
            continue
        if (
            lib.source_version(BUILTIN, m) != source.version
            or lib.count(m, collection=BUILTIN) == 0
        ):
            say(f"building the builtin {m.value} catalog records")
            write_records(lib, source)
