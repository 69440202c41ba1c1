"""The scripted "bell" user on the real library, the real default features and a real store.

Issue 6, done-when: a scripted user who consistently prefers behaviors with one attribute (tag
"bell") moves the suggestions; after 15 answers ≥ 3 of the top 5 carry it. Here the auditory
library (972 sounds, 72 tagged "bell": base rate 7.4 %), the features the app uses for a new
user (``library_features_provider``: the self-supervised autoencoder produced at first use,
next to the tags' latent-semantic embedding), a real SQLite store and the :class:`Suggester`
the app runs. Each of 15 quick choices shows the suggester's
``next_query`` (what the app's quick choice shows), the user picks an option tagged "bell" when
there is one and "none of these" otherwise, and the answer is logged through the store as the
app logs it (presented set of context ``query``, then the answer).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.names import BehaviorRef, Modality, Signal

pytestmark = pytest.mark.slow

SEEDS = (0, 1, 2)
N_ANSWERS = 15
TAG = "bell"
SIGNAL = Signal.HAS_INFO
MODALITY = Modality.AUDITORY


@dataclass
class Run:
    """One scripted user's session."""

    user: str
    seed: int
    before: list[BehaviorRef]
    after: list[BehaviorRef] = field(default_factory=list)
    asked: list[list[BehaviorRef]] = field(default_factory=list)
    answered: list[BehaviorRef | None] = field(default_factory=list)
    n_evidence: int = 0
    scores_finite: bool = False
    seconds: float = 0.0


@dataclass
class Scenario:
    home: Path
    lib: object
    store: object
    bell: set[BehaviorRef]
    n_items: int
    model: str
    model_seconds: float
    dim: int
    runs: list[Run]


def _has_tag(lib, ref: BehaviorRef) -> bool:
    return TAG in lib.get(ref).tags


@pytest.fixture(scope="module")
def scenario(pretrained_copier, tmp_path_factory):
    from kuri_customizer.learning.features.embeddings import default_model
    from kuri_customizer.learning.preference.providers import library_features_provider
    from kuri_customizer.learning.preference.suggest import Suggester
    from kuri_customizer.library import open_library
    from kuri_customizer.store import Store

    home = pretrained_copier(tmp_path_factory.mktemp("bell_real") / "home")
    lib = open_library(home, build=False)
    store = Store.open(home)
    refs = lib.refs(MODALITY)
    bell = {r for r in refs if _has_tag(lib, r)}
    runs = []
    for seed in SEEDS:
        user = f"bell-lover-{seed}"
        store.user(user, create=True)
        t0 = time.perf_counter()
        sug = Suggester(
            store, library_features_provider(home, lib, user=user), user=user, seed=seed
        )
        run = Run(user, seed, [s.ref for s in sug.suggest(SIGNAL, MODALITY, top=5)])
        for _ in range(N_ANSWERS):
            options = sug.next_query(SIGNAL, MODALITY)
            shown = store.log_presented(user, SIGNAL, MODALITY, options, context="query")
            choice = next((r for r in options if r in bell), None)
            store.log_query_answer(user, SIGNAL, MODALITY, options, choice, presented_id=shown)
            run.asked.append(list(options))
            run.answered.append(choice)
        run.after = [s.ref for s in sug.suggest(SIGNAL, MODALITY, top=5)]
        run.n_evidence = sug.n_evidence(SIGNAL, MODALITY)
        _, scores, sigma = sug.scores(SIGNAL, MODALITY)
        run.scores_finite = bool(np.all(np.isfinite(scores)) and np.all(np.isfinite(sigma)))
        run.seconds = time.perf_counter() - t0
        runs.append(run)
    model = default_model(home, lib, MODALITY, user=runs[0].user, signal=SIGNAL)
    trained_s = float(model.meta.get("metrics", {}).get("seconds") or 0.0)
    _, feats = library_features_provider(home, lib, user=runs[0].user)(MODALITY, SIGNAL)
    yield Scenario(home, lib, store, bell, len(refs), model.name, trained_s, feats.shape[1], runs)
    store.close()
    lib.close()


def _summary(sc: Scenario) -> str:
    return "; ".join(
        f"seed {r.seed}: top 5 bell {sum(x in sc.bell for x in r.before)} → "
        f"{sum(x in sc.bell for x in r.after)}, bell options shown "
        f"{sum(x in sc.bell for q in r.asked for x in q)}/{3 * N_ANSWERS}, {r.seconds:.1f} s"
        for r in sc.runs
    )


def test_the_scripted_user_is_logged_like_the_app_and_moves_the_suggestions(scenario) -> None:
    sc = scenario
    print(
        f"\nfeatures {sc.model} (trained in {sc.model_seconds:.0f} s) + tags, d = {sc.dim}; "
        f"base rate {len(sc.bell)}/{sc.n_items}; {_summary(sc)}"
    )
    assert sc.model.startswith("pretrained.auditory.")  # a new user gets the default features
    assert len(sc.bell) == 72 and sc.n_items == 972
    base_rate = len(sc.bell) / sc.n_items
    for run in sc.runs:
        answers = sc.store.query_answers(user=run.user, signal=SIGNAL, modality=MODALITY)
        assert [list(a.options) for a in answers] == run.asked
        # "none of these" is stored as choice None; a bell option is stored as itself
        assert [a.choice for a in answers] == run.answered
        assert all(
            (c is None) == (not set(q) & sc.bell)
            for q, c in zip(run.asked, run.answered, strict=True)
        )
        sets = sc.store.presented_sets(user=run.user, modality=MODALITY)
        assert [list(p.shown) for p in sets if p.context == "query"] == run.asked
        assert all(len(set(q)) == 3 and all(r.modality is MODALITY for r in q) for q in run.asked)
        assert run.n_evidence == N_ANSWERS
        assert run.scores_finite
        # before any answer the top 5 holds bell items at the base rate (5 × 7.4 % = .37)
        assert sum(r in sc.bell for r in run.before) <= 1, run.before
        assert len(run.after) == 5 and run.after != run.before
        rejected = {r for q, c in zip(run.asked, run.answered, strict=True) if c is None for r in q}
        assert not rejected & set(run.after)  # every option of a "none of these" is excluded
    assert base_rate < 0.08


def test_after_15_answers_three_of_the_top_5_carry_bell(scenario) -> None:
    sc = scenario
    base_rate = len(sc.bell) / sc.n_items
    counts = [sum(r in sc.bell for r in run.after) for run in sc.runs]
    assert all(n >= 3 for n in counts), f"{sc.model}: {_summary(sc)}"
    assert min(counts) / 5 > 3 * base_rate
