"""On-device learning and find-rank: does retraining on a session's explorations help?

    .venv/bin/python benchmarks/bench_find_ondevice.py [--data-dir D] [--study ../shared/clea-study]
        [--population study|simulated|both] [--epochs 40] [--tune-epochs 10]

For each person × signal with a final kinetic behavior f (as in ``evaluate --task find``): the
population model of their fold (the listwise ``nce`` features, trained without their fold),
then a **personal fine-tune** of it on that person's own presented lists that do not contain f,
pooled over the four signals (what a device learns from one session; no list that showed f).
Find-rank through the app's suggester with (a) the population features and the session's
evidence as tries / answers only, (b) the fine-tuned features and the same evidence. Paired
Wilcoxon over people. Prints CPU and wall time.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

REPO = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=None)
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    ap.add_argument("--population", default="both")
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--tune-epochs", type=int, default=10)
    ap.add_argument("--max-cases", type=int, default=None)
    args = ap.parse_args()
    import torch
    from scipy.stats import wilcoxon

    torch.set_num_threads(1)
    from kuri_customizer import paths
    from kuri_customizer.evaluation.find import _provider, log_pieces, make_suggester, mid_rank
    from kuri_customizer.evaluation.find_data import simulated_find_data, study_find_data
    from kuri_customizer.learning.features.inputs import library_inputs
    from kuri_customizer.learning.features.listwise import ListwiseConfig, train_listwise
    from kuri_customizer.library import open_library
    from kuri_customizer.library.build import write_records
    from kuri_customizer.names import Modality
    from kuri_customizer.store import Store

    home = paths.data_dir(args.data_dir)
    lib = open_library(home, build=False, progress=False)
    if lib.count(Modality.KINETIC) == 0:
        write_records(lib, lib.source(Modality.KINETIC))
    table = library_inputs(home, lib, Modality.KINETIC)
    pops = ["study", "simulated"] if args.population == "both" else [args.population]
    for pop in pops:
        c0, w0 = time.process_time(), time.perf_counter()
        data = (
            study_find_data(lib, table, args.study, Modality.KINETIC)
            if pop == "study"
            else simulated_find_data(lib, table, Modality.KINETIC)
        )
        cases = data.cases[: args.max_cases] if args.max_cases else data.cases
        cfg = ListwiseConfig(Modality.KINETIC, dim=16, epochs=args.epochs, patience=30)
        pop_model = {}
        for fold in sorted(set(data.folds.values())):
            sets = [s for s in data.sets if data.folds.get(s.user) != fold]
            pop_model[fold] = train_listwise(cfg, data.x, data.refs, sets)
        t_pop = time.process_time() - c0
        tune_cfg = ListwiseConfig(Modality.KINETIC, dim=16, epochs=args.tune_epochs, patience=0,
                                  val_fraction=0.0)  # fmt: skip
        index = {r: i for i, r in enumerate(data.refs)}
        rows = []
        n_lists = []
        t_tune = 0.0
        with tempfile.TemporaryDirectory() as tmp:
            for ci, c in enumerate(cases):
                fold = data.folds[c.user]
                base = pop_model[fold]
                own = [s for s in data.sets if s.user == c.user and c.target not in s.options]
                n_lists.append(len(own))
                feats = {"population": base.features[None]}
                if own:
                    t = time.process_time()
                    tuned = train_listwise(tune_cfg, data.x, data.refs, own, init=base)
                    t_tune += time.process_time() - t
                    feats["fine-tuned"] = tuned.features[None]
                else:
                    feats["fine-tuned"] = base.features[None]
                store = Store.open(Path(tmp) / f"c{ci}")
                for other, per in data.finals.items():
                    if other != c.user:
                        for sig, ref in per.items():
                            store.finalize(other, sig, data.modality, ref)
                log_pieces(store, "me-all", c.signal, c.modality, c.pieces)
                for name, f in feats.items():
                    for user, k in (("me-0", "0"), ("me-all", "all")):
                        sug = make_suggester(store, _provider(data.refs, {None: f}), user=user,
                                             seed=0, n_particles=768)  # fmt: skip
                        _, scores, allowed, _ = sug.ranking(c.signal, c.modality)
                        rows.append(
                            (
                                c.user,
                                c.signal.value,
                                name,
                                k,
                                mid_rank(scores, allowed, index[c.target]),
                            )
                        )
                store.close()
        print(f"\n## {pop} / kinetic: {len(cases)} cases; own lists without f per case: median "
              f"{np.median(n_lists):.0f}, mean {np.mean(n_lists):.1f}, cases with none: "
              f"{sum(n == 0 for n in n_lists)}")  # fmt: skip
        print(
            f"population models: {t_pop:.0f} CPU s (6 folds, {args.epochs} epochs max); "
            f"fine-tunes: {t_tune:.0f} CPU s total ({args.tune_epochs} epochs each)"
        )
        print("\n| features | k | median find-rank [q1–q3] | top 100 |")
        print("|---|---|---|---|")
        by_features: dict[tuple[str, str], dict[tuple[str, str], float]] = {}
        for u, sig_value, name, k, r in rows:
            by_features.setdefault((name, k), {})[(u, sig_value)] = r
        for (name, k), vals in by_features.items():
            x = np.array(list(vals.values()))
            print(f"| {name} | {k} | {np.median(x):.0f} [{np.percentile(x, 25):.0f}–"
                  f"{np.percentile(x, 75):.0f}] | {np.mean(x <= 100):.2f} |")  # fmt: skip
        for k in ("0", "all"):
            a, b = by_features[("fine-tuned", k)], by_features[("population", k)]
            users = sorted({u for u, _ in a})
            pa = np.array([np.mean([v for (u2, _), v in a.items() if u2 == u]) for u in users])
            pb = np.array([np.mean([v for (u2, _), v in b.items() if u2 == u]) for u in users])
            d = pa - pb
            p = float(wilcoxon(pa, pb).pvalue) if np.any(d != 0) else 1.0
            print(f"\nk = {k}: fine-tuned vs population, per-person mean rank: median "
                  f"{np.median(pa):.0f} vs {np.median(pb):.0f}; better for {int(np.sum(d < 0))}, "
                  f"worse for {int(np.sum(d > 0))}, same {int(np.sum(d == 0))} of {len(users)}; "
                  f"Wilcoxon p = {p:.3g}")  # fmt: skip
        print(
            f"\n{pop}: CPU {time.process_time() - c0:.0f} s, wall {time.perf_counter() - w0:.0f} s"
        )


if __name__ == "__main__":
    main()
