"""Why CLEA's explored-explored triplets do not transfer on the study's kinetic data.

    .venv/bin/python benchmarks/bench_find_why.py [--data-dir D] [--study ../shared/clea-study]

Three tables, from the designers' de-duplicated kinetic search lists (no training involved):

1. **Triplet accuracy by orientation.** CLEA draws a triplet from a list either from the explored
   side (anchor, positive tried; negative ignored) or from the ignored side (anchor, positive
   ignored; negative tried). Accuracy = d(a, p) < d(a, n) under: the known recipe attributes
   (tilt, pan, eyes, easing), a bag of tags, and the untrained (seeded) encoder.
2. **What is alike.** Mean cosine, under the recipe attributes, of pairs in the same list:
   explored-explored, explored-ignored, ignored-ignored; and of the finals of two designers for
   the same signal vs for different signals.
3. **What is shared across people.** For each designer and signal: the AUC, over the library,
   of "how often the *other* designers explored this item for this signal" at separating this
   designer's explored items from the rest of their lists (a population prior with no features),
   and the same for finals (how many other designers finalized an item with the same recipe
   parts).
4. **Feature-free population priors at k = 0**, among them a naive Bayes over the four recipe
   parts fitted on the other designers' finals for the signal, and the same fitted in-sample on
   every designer's final (the person's own included): a ceiling for any population prior that
   treats a movement as its parts; and how one signal's finals spread over each part.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

REPO = Path(__file__).resolve().parent.parent


def unit(f: np.ndarray) -> np.ndarray:
    f = f - f.mean(axis=0, keepdims=True)
    return f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-12)


def _rank(scores: np.ndarray, target: int | None) -> float:
    from kuri_customizer.evaluation.find import mid_rank

    assert target is not None
    return mid_rank(scores, np.ones(len(scores), dtype=bool), int(target))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=None)
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    from kuri_customizer import paths
    from kuri_customizer.evaluation.attributes import recipe_attributes
    from kuri_customizer.evaluation.features import tag_method_features
    from kuri_customizer.learning.features.encoders import make_net
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.learning.study import load_explorations, load_final_signals
    from kuri_customizer.library import open_library
    from kuri_customizer.library.build import write_records
    from kuri_customizer.names import Modality, Signal

    c0, w0 = time.process_time(), time.perf_counter()
    home = paths.data_dir(args.data_dir)
    lib = open_library(home, build=False, progress=False)
    if lib.count(Modality.KINETIC) == 0:
        write_records(lib, lib.source(Modality.KINETIC))
    refs, A, _ = recipe_attributes(lib, Modality.KINETIC)
    row = {r: i for i, r in enumerate(refs)}
    table = library_inputs(home, lib, Modality.KINETIC)
    assert list(table.refs) == refs
    net = make_net(Modality.KINETIC, 16, "random", seed=0)
    untrained = net.embed(torch.as_tensor(np.asarray(table.x, dtype=np.float32))).numpy()
    tags = tag_method_features([b.tags for b in lib.get_many(refs)], 16, seed=16)
    feats = {
        "recipe attributes": unit(A),
        "tags (16-d)": unit(tags),
        "untrained encoder": unit(untrained),
    }
    sets = [
        s
        for s in load_explorations(args.study)
        if s.modality is Modality.KINETIC and s.kind == "search"
    ]
    lists = []
    for s in sets:
        ex_ids = sorted({row[r] for r in s.explored if r in row})
        ig_ids = sorted({row[r] for r in s.ignored if r in row} - set(ex_ids))
        if ex_ids and ig_ids:
            lists.append((s.user, s.signal, np.array(ex_ids), np.array(ig_ids)))
    rng = np.random.default_rng(0)
    print(f"# {len(lists)} kinetic search lists of {len({u for u, *_ in lists})} designers; "
          f"median {np.median([len(e) for _, _, e, _ in lists]):.0f} tried of "
          f"{np.median([len(e) + len(i) for _, _, e, i in lists]):.0f} shown")  # fmt: skip

    print("\n## 1. Triplet accuracy by orientation (2,000 seeded triplets per orientation)\n")
    print("| features | explored side (a, p tried) | ignored side (a, p ignored) | CLEA's mix |")
    print("|---|---|---|---|")
    for name, feat in feats.items():
        acc = {}
        for side in ("explored", "ignored"):
            ok = []
            for _ in range(2000):
                _, _, ex, ig = lists[int(rng.integers(len(lists)))]
                same, other = (ex, ig) if side == "explored" else (ig, ex)
                if len(same) < 2:
                    continue
                a, p = rng.choice(same, 2, replace=False)
                neg_i = rng.choice(other)
                ok.append(
                    float(np.sum((feat[a] - feat[p]) ** 2) < np.sum((feat[a] - feat[neg_i]) ** 2))
                )
            acc[side] = (float(np.mean(ok)), len(ok))
        mix = (acc["explored"][0] * acc["explored"][1] + acc["ignored"][0] * acc["ignored"][1]) / (
            acc["explored"][1] + acc["ignored"][1]
        )
        print(f"| {name} | {acc['explored'][0]:.3f} (n {acc['explored'][1]}) | "
              f"{acc['ignored'][0]:.3f} (n {acc['ignored'][1]}) | {mix:.3f} |")  # fmt: skip

    print("\n## 2. What is alike: mean cosine under the recipe attributes\n")
    U = feats["recipe attributes"]
    ee, ei, ii = [], [], []
    for _, _, ex, ig in lists:
        S = U[ex] @ U[ex].T
        if len(ex) > 1:
            ee.append(float(S[np.triu_indices(len(ex), 1)].mean()))
        ei.append(float((U[ex] @ U[ig].T).mean()))
        T = U[ig] @ U[ig].T
        ii.append(float(T[np.triu_indices(len(ig), 1)].mean()))
    finals = [f for f in load_final_signals(args.study) if f.kinetic is not None]
    same_sig: list[float] = []
    diff_sig: list[float] = []
    for a in range(len(finals)):
        for b in range(a + 1, len(finals)):
            fa, fb = finals[a], finals[b]
            if fa.pid == fb.pid:
                continue
            cos_ab = float(U[fa.kinetic] @ U[fb.kinetic])  # type: ignore[index]
            (same_sig if fa.signal is fb.signal else diff_sig).append(cos_ab)
    print("| pairs | mean cos | n |")
    print("|---|---|---|")
    for name, cosines in (("explored-explored, same list", ee), ("explored-ignored, same list", ei),
                    ("ignored-ignored, same list", ii),
                    ("finals of two designers, same signal", same_sig),
                    ("finals of two designers, different signals", diff_sig)):  # fmt: skip
        print(f"| {name} | {np.mean(cosines):.3f} | {len(cosines)} |")
    print("\n## 3. What is shared across people (a population prior with no features)\n")
    n = len(refs)
    explored_by: dict[tuple[str, Signal], set[int]] = {}
    for u, sig, ex, _ in lists:
        explored_by.setdefault((u, sig), set()).update(int(i) for i in ex)
    aucs: list[float] = []
    aucs_other: list[float] = []
    for (u, sig), mine in explored_by.items():
        count = np.zeros(n)
        count_other = np.zeros(n)
        for (v, sig2), theirs in explored_by.items():
            if v == u:
                continue
            (count if sig2 is sig else count_other)[list(theirs)] += 1
        shown: set[int] = set()
        for u2, s2, ex, ig in lists:
            if u2 == u and s2 is sig:
                shown.update(int(i) for i in np.r_[ex, ig])
        neg = np.array(sorted(shown - mine))
        pos = np.array(sorted(mine))
        if not len(neg):
            continue
        for c, out in ((count, aucs), (count_other, aucs_other)):
            d = c[pos][:, None] - c[neg][None, :]
            out.append(float(np.mean((d > 0) + 0.5 * (d == 0))))
    print(
        "| prior | mean AUC (explored vs the rest of the designer's own lists) | designer-signals |"
    )
    print("|---|---|---|")
    print(f"| other designers' tries, same signal | {np.mean(aucs):.3f} | {len(aucs)} |")
    print(
        f"| other designers' tries, other signals | {np.mean(aucs_other):.3f} | {len(aucs_other)} |"
    )
    n_exact = sum(
        1 for f in finals
        if any(g.kinetic == f.kinetic and g.pid != f.pid and g.signal is f.signal for g in finals)
    )  # fmt: skip
    print(f"\nfinals that another designer finalized too (same signal): {n_exact} of {len(finals)}")
    print("\n## 4. Feature-free population priors: find-rank of each final at k = 0\n")
    print("Each item scored by the other designers' finals alone (mid-ranks over ties, 1 = first).")
    fields = ("tilt", "pan", "eyelids", "easing")
    R = np.array([[b.recipe[k] for k in fields] for b in lib.get_many(refs)])
    tried_by: dict[tuple[str, Signal], np.ndarray] = {}
    for u, sig, ex, _ in lists:
        tried = tried_by.setdefault((u, sig), np.zeros(n))
        tried[ex] = 1
    priors: dict[str, list[float]] = {k: [] for k in (
        "same recipe parts as others' finals, same signal",
        "same recipe parts as others' finals, any signal",
        "others' finals, exact item, same signal",
        "others' tries, same signal",
        "others' tries, any signal",
        "recipe-part frequencies of others' finals (naive Bayes), same signal",
        "CEILING: the same fitted on every final, the person's own included",
    )}  # fmt: skip

    def naive_bayes(pool: list, alpha: float = 1.0) -> np.ndarray:
        """Σ over the 4 recipe parts of log (count in the pool's finals + α) / (|pool| + α·V)."""
        out = np.zeros(n)
        for j in range(len(fields)):
            levels = np.unique(R[:, j])
            cnt = {v: sum(R[g.kinetic, j] == v for g in pool) for v in levels.tolist()}  # type: ignore[index]
            logp = {
                v: np.log((c + alpha) / (len(pool) + alpha * len(levels))) for v, c in cnt.items()
            }
            out += np.array([logp[v] for v in R[:, j].tolist()])
        return out

    for f in finals:
        others = [g for g in finals if g.pid != f.pid]
        same_pool = [g for g in others if g.signal is f.signal]
        priors["recipe-part frequencies of others' finals (naive Bayes), same signal"].append(
            _rank(naive_bayes(same_pool), f.kinetic)
        )
        priors["CEILING: the same fitted on every final, the person's own included"].append(
            _rank(naive_bayes([g for g in finals if g.signal is f.signal]), f.kinetic)
        )
        for key, pool in (("same signal", [g for g in others if g.signal is f.signal]),
                          ("any signal", others)):  # fmt: skip
            score = np.zeros(n)
            for j in range(len(fields)):
                vals, cnt = np.unique([R[g.kinetic, j] for g in pool], return_counts=True)  # type: ignore[index]
                freq = dict(zip(vals.tolist(), cnt.tolist(), strict=True))
                score += np.log1p(np.array([freq.get(v, 0) for v in R[:, j]]))
            priors[f"same recipe parts as others' finals, {key}"].append(_rank(score, f.kinetic))
        exact = np.zeros(n)
        for g in others:
            if g.signal is f.signal:
                exact[g.kinetic] += 1  # type: ignore[index]
        priors["others' finals, exact item, same signal"].append(_rank(exact, f.kinetic))
        for key, same_only in (("same signal", True), ("any signal", False)):
            score = np.zeros(n)
            for (u, sig), c in tried_by.items():
                if u != f"study:{f.pid}" and (sig is f.signal or not same_only):
                    score += c
            priors[f"others' tries, {key}"].append(_rank(score, f.kinetic))
    print("\n| prior | median find-rank [q1–q3] | top 100 | n |")
    print("|---|---|---|---|")
    for name, ranks in priors.items():
        x = np.array(ranks)
        print(f"| {name} | {np.median(x):.0f} [{np.percentile(x, 25):.0f}–{np.percentile(x, 75):.0f}] | "
              f"{np.mean(x <= 100):.2f} | {len(x)} |")  # fmt: skip
    print("\nHow the finals of one signal spread over the recipe parts (distinct values among the "
          "signal's finals of the library's; the most common value's share of the finals):\n")  # fmt: skip
    print("| signal | finals | " + " | ".join(fields) + " |")
    print("|---|---|" + "---|" * len(fields))
    for sig in Signal:
        pool = [g for g in finals if g.signal is sig]
        if not pool:
            continue
        cells = []
        for j in range(len(fields)):
            vals, cnt = np.unique([R[g.kinetic, j] for g in pool], return_counts=True)  # type: ignore[index]
            cells.append(
                f"{len(vals)} of {len(np.unique(R[:, j]))}; top {cnt.max() / len(pool):.2f}"
            )
        print(f"| {sig.value} | {len(pool)} | " + " | ".join(cells) + " |")
    print(f"\ntotal CPU {time.process_time() - c0:.1f} s, wall {time.perf_counter() - w0:.1f} s")


if __name__ == "__main__":
    main()
