"""Do tries help as evidence? Measured on the real study 1 designers (kinetic).

    .venv/bin/python benchmarks/bench_tries_real.py [--data-dir D] [--study ../shared/clea-study]

For every designer and signal with a final kinetic behavior, the posterior (the app's linear
reward, N = 768 particles) is given that designer's evidence for the signal and scores the
whole library (2,125 movements, the study's kinetic ids). Reported: where the behavior the
designer finally chose lands, as a percentile of the library (1 = the top; .5 = chance).

Leakage: the final behavior itself is removed from the evidence first — from every presented
list (its try, or its being ignored) and every 3-option query that showed it (dropped) — so the
evidence can only point *towards* it (the other items tried, chosen or passed over), never at
it. The data have no timestamps, so "evidence before the decision" cannot be cut more finely.

Conditions (rows):
- ``queries``: the designer's 3-option answers only (the app's default; tries weight 0);
- ``queries + tries w``: plus every try as weak evidence (tried vs the rest of its list), w =
  .1, .3, 1;
- ``tries .3 only``: tries without the answers;
- ``nearest tried``: no model; an item's score is its highest cosine to a tried item;
- ``none``: no evidence (every score 0, percentile .5).

Features: the content features the app uses for a new user (the self-supervised autoencoder
unless population models were trained in the data directory), a bag of tags (16-d random
projection, the evaluation's baseline), and the app's suggestion features: content joined by
the 32-d latent-semantic tag embedding (:mod:`kuri_customizer.learning.features.tagfeatures`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kuri_customizer.learning.preference.rewards._threads import single_blas_thread  # noqa: E402
from kuri_customizer.learning.preference.rewards.evidence import (  # noqa: E402
    ChoiceEvidence,
    Evidence,
    ExplorationEvidence,
)
from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward  # noqa: E402
from kuri_customizer.names import Modality  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
WEIGHTS = (0.1, 0.3, 1.0)


def normalize(feats: np.ndarray) -> np.ndarray:
    """As the app's Suggester: centered, mean row norm 1."""
    f = feats - feats.mean(axis=0, keepdims=True)
    return f / max(float(np.mean(np.linalg.norm(f, axis=1))), 1e-12)


def percentile(scores: np.ndarray, target: int) -> float:
    """Fraction of the library scored below ``target`` (ties count half)."""
    s = scores[target]
    below = float(np.sum(scores < s))
    ties = float(np.sum(scores == s)) - 1.0
    return (below + 0.5 * ties) / (scores.size - 1)


def posterior_scores(
    feats: np.ndarray, evidence: Sequence[Evidence], *, seed: int
) -> np.ndarray | None:
    if not evidence:
        return None
    model = LinearBayesReward(feats.shape[1], rng=np.random.default_rng(seed))
    model.update(list(evidence))
    return model.expected_reward(feats)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=None, help="data dir (default: the app's)")
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    args = ap.parse_args()
    if not (args.study / "exploration").is_dir():
        raise SystemExit(f"--study {args.study}: not the study folder (no exploration/ in it)")

    from kuri_customizer import paths
    from kuri_customizer.evaluation.attributes import library_tags
    from kuri_customizer.evaluation.features import tag_method_features
    from kuri_customizer.learning.features.embeddings import default_model, library_embeddings
    from kuri_customizer.learning.features.tagfeatures import hybrid_features
    from kuri_customizer.learning.study import (
        filter_sets,
        load_explorations,
        load_final_signals,
        load_queries,
    )
    from kuri_customizer.library import open_library

    home = paths.data_dir(args.data_dir)
    t0 = time.time()
    lib = open_library(home, build=True, progress=True)
    refs, ae = library_embeddings(home, lib, Modality.KINETIC)
    key = default_model(home, lib, Modality.KINETIC).key
    tags = tag_method_features(library_tags(lib, refs), 16, seed=0)
    index = {r.id: i for i, r in enumerate(refs)}
    print(f"# library and features ready in {time.time() - t0:.0f} s; default features: {key}")

    sets = filter_sets(load_explorations(args.study), modality=Modality.KINETIC)
    queries = [q for q in load_queries(args.study) if q.modality is Modality.KINETIC]
    finals = [f for f in load_final_signals(args.study) if f.kinetic is not None]

    features = {
        "content: " + key.split("@")[0]: normalize(ae),
        "tags": normalize(tags),
        "the app's [content | tags]": normalize(hybrid_features(refs, ae, lib, Modality.KINETIC)),
    }
    conditions = ["none", "queries", *[f"queries + tries {w:g}" for w in WEIGHTS]]
    blends = (0.01, 0.1, 0.5)  # weight of the standardized prior beside z(nearest tried)
    conditions += ["tries .3 only", "nearest tried", "signal prior"]
    conditions += [f"nearest tried + {b:g} prior" for b in blends]
    from kuri_customizer.learning.preference.priors import SignalPrior

    prior = SignalPrior(home, lib)
    results: dict[str, dict[str, list[float]]] = {
        name: {c: [] for c in conditions} for name in features
    }
    n_cases = 0
    with single_blas_thread():
        for case, fin in enumerate(finals):
            assert fin.kinetic is not None
            target = index.get(fin.kinetic)
            user = f"study:{fin.pid}"
            mine = [s for s in sets if s.user == user and s.signal is fin.signal]
            qs = [
                q
                for q in queries
                if q.pid == fin.pid and q.signal is fin.signal and fin.kinetic not in q.options
            ]
            if target is None or not (mine or qs):
                continue
            n_cases += 1
            for name, f in features.items():
                answers: list[Evidence] = [
                    ChoiceEvidence(f[[index[i] for i in q.options]], q.choice) for q in qs
                ]
                tries: dict[float, list[Evidence]] = {w: [] for w in (*WEIGHTS, 0.3)}
                tried_rows: list[int] = []
                for s in mine:
                    ign = [index[r.id] for r in s.ignored if r.id in index and r.id != fin.kinetic]
                    for r in s.explored:
                        if r.id in index and r.id != fin.kinetic:
                            tried_rows.append(index[r.id])
                            for w in tries:
                                tries[w].append(
                                    ExplorationEvidence(f[index[r.id]], f[ign], weight=w)
                                )
                res = results[name]
                res["none"].append(0.5)
                got = posterior_scores(f, answers, seed=case)
                res["queries"].append(0.5 if got is None else percentile(got, target))
                for w in WEIGHTS:
                    got = posterior_scores(f, answers + tries[w], seed=case)
                    res[f"queries + tries {w:g}"].append(
                        0.5 if got is None else percentile(got, target)
                    )
                got = posterior_scores(f, tries[0.3], seed=case)
                res["tries .3 only"].append(0.5 if got is None else percentile(got, target))
                p = prior.prior(fin.signal, Modality.KINETIC)
                assert p is not None and [r.id for r in p.refs] == [r.id for r in refs]
                res["signal prior"].append(percentile(p.scores, target))
                if tried_rows:
                    unit = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-12)
                    near = (unit @ unit[tried_rows].T).max(axis=1)
                    res["nearest tried"].append(percentile(near, target))
                    z = (near - near.mean()) / (near.std() + 1e-12)
                    for b in blends:  # as the Suggester's "tries" basis with PRIOR_* = b
                        res[f"nearest tried + {b:g} prior"].append(
                            percentile(z + b * p.scores, target)
                        )
                else:
                    res["nearest tried"].append(0.5)
                    for b in blends:
                        res[f"nearest tried + {b:g} prior"].append(percentile(p.scores, target))

    print(
        f"\n## Where the designer's final kinetic behavior ranks ({n_cases} designer × signal "
        "cases; the final itself removed from the evidence)"
    )
    print("##    percentile in the library: 1 = top, .5 = chance; mean ± s.e., median, top-10 %")
    for name, res in results.items():
        print(f"\n### features: {name}")
        print(f"{'evidence':<22} {'mean':>6} {'± s.e.':>7} {'median':>7} {'top 10%':>8}")
        for c in conditions:
            x = np.array(res[c])
            se = float(x.std(ddof=1) / np.sqrt(x.size)) if x.size > 1 else float("nan")
            print(f"{c:<22} {x.mean():6.3f} {se:7.3f} {np.median(x):7.3f} {np.mean(x >= 0.9):8.2f}")
    print(f"\ntotal {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
