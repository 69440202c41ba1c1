"""Held-out pair accuracy of the find-rank candidates (study 2 kinetic ranking participants).

    .venv/bin/python benchmarks/bench_find_pairs.py --data-dir DIR [--study ../shared/clea-study]

The features of ``evaluate --task find`` (its cache in DIR/cache/find-rank is reused: the
population models of fold 0, trained on 20 of the 25 designers; the 14 ranking participants are
other people) scored as docs/evaluation.md scores completeness: per participant, 3 seeded 70/30
splits of their 100 pairs, a neural reward fitted on the 70, accuracy on the 30. Mean ± s.e.
over participants; paired t-test against ``default``. Prints CPU and wall time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

REPO = Path(__file__).resolve().parent.parent
METHODS = ("tags", "text", "ae", "default", "clea", "clea+ae", "nce", "nce+tags", "nce-sig+tags")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=None)
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cache", type=Path, default=None, help="default: DIR/cache/find-rank")
    args = ap.parse_args()
    import torch
    from scipy.stats import ttest_rel

    torch.set_num_threads(1)
    from kuri_customizer import paths
    from kuri_customizer.evaluation import protocol
    from kuri_customizer.evaluation.datasets import study_dataset
    from kuri_customizer.evaluation.find import (
        FeatureCache,
        FindSettings,
        method_features,
        study_find_data,
    )
    from kuri_customizer.evaluation.runner import _neural_fitter
    from kuri_customizer.learning.inputs import library_inputs
    from kuri_customizer.library import open_library
    from kuri_customizer.names import Modality, Signal

    c0, w0 = time.process_time(), time.perf_counter()
    home = paths.data_dir(args.data_dir)
    lib = open_library(home, build=False, progress=False)
    table = library_inputs(home, lib, Modality.KINETIC)
    data = study_find_data(lib, table, args.study, Modality.KINETIC)
    ds = study_dataset(lib, table, args.study, Modality.KINETIC)
    cache = FeatureCache(args.cache or paths.cache_dir(home) / "find-rank")
    memo: dict = {}
    fit = _neural_fitter(60)
    res: dict[str, list[float]] = {}
    for m in METHODS:
        feats, _ = method_features(data, m, 0, FindSettings(), lib=lib, cache=cache, memo=memo)
        accs = []
        for part in ds.participants:
            F = feats.get(part.signal if isinstance(part.signal, Signal) else None, feats.get(None))
            sc = protocol.score_participant(
                np.asarray(F), part, seeds=list(range(args.seeds)), fit=fit, n_queries=0
            )
            accs.append(float(sc.tpa_test))
        res[m] = accs
    print(f"\n## Held-out pair accuracy, {len(ds.participants)} kinetic ranking participants "
          f"(30 test pairs, {args.seeds} splits)\n")  # fmt: skip
    print("| method | mean ± s.e. | vs default: paired t p |")
    print("|---|---|---|")
    for m, v in res.items():
        x = np.array(v)
        p = float(ttest_rel(x, res["default"]).pvalue) if m != "default" else float("nan")
        print(f"| {m} | {x.mean():.3f} ± {x.std(ddof=1) / np.sqrt(len(x)):.3f} | {p:.3g} |")
    print(f"\nCPU {time.process_time() - c0:.0f} s, wall {time.perf_counter() - w0:.0f} s")


if __name__ == "__main__":
    main()
