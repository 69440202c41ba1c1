"""The fresh-install cold start on the study's real designers: k = 0 rank of their finals.

    .venv/bin/python benchmarks/bench_prior_real.py [--data-dir D] [--study ../shared/clea-study]

For every designer × signal with a final kinetic movement (``final_signals.csv``, −2 = none;
the built-in kinetic library uses the study's ids), the final's rank among the 2,125
movements under (a) the signal-semantics prior a fresh install has
(:func:`kuri_customizer.learning.priors.default_prior`, no study data: the population part is
off), (b) id order, (c) a seeded random order (mean rank over 20 seeds). Ranks are mid-ranks
over ties (1 = first). Paired Wilcoxon signed-rank tests (two-sided) of (a) against (b) and
(c). Prints medians, quartiles, top-10/top-100 shares, the per-signal medians and the CPU time.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.stats import rankdata, wilcoxon

REPO = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=None, help="a data dir with the library")
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import torch

    torch.set_num_threads(1)
    from kuri_customizer.learning.priors import SignalPrior
    from kuri_customizer.learning.study import load_final_signals
    from kuri_customizer.library import open_library
    from kuri_customizer.names import SIGNALS, Modality

    if not (args.study / "exploration" / "final_signals.csv").is_file():
        raise SystemExit(f"study data not found at {args.study}")
    root = args.data_dir or Path(tempfile.mkdtemp(prefix="kuri-prior-"))
    lib = open_library(root, build=True, progress=False)
    c0, t0 = time.process_time(), time.perf_counter()
    prior = SignalPrior(root, lib, study_dir=None)
    finals = [f for f in load_final_signals(args.study) if f.kinetic is not None]
    ranks: dict[str, list[float]] = {"prior": [], "id order": [], "random": []}
    per_signal: dict[str, list[float]] = {s.value: [] for s in SIGNALS}
    n = lib.count(Modality.KINETIC)
    for f in finals:
        p = prior.prior(f.signal, Modality.KINETIC)
        assert p is not None
        index = {r.id: i for i, r in enumerate(p.refs)}
        i = index[int(f.kinetic)]  # type: ignore[arg-type]
        r_prior = float(rankdata(-p.scores, method="average")[i])
        ranks["prior"].append(r_prior)
        per_signal[f.signal.value].append(r_prior)
        ranks["id order"].append(float(i + 1))
        rnd = [
            float(np.random.default_rng([seed, 7]).permutation(n)[i] + 1)
            for seed in range(args.seeds)
        ]
        ranks["random"].append(float(np.mean(rnd)))
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    print(f"kinetic finals: {len(finals)} designer × signal cases, library of {n}")
    print("\n| order | median rank | quartiles | top 10 | top 100 |")
    print("|---|---|---|---|---|")
    for name, rs in ranks.items():
        a = np.array(rs)
        q1, q2, q3 = np.percentile(a, [25, 50, 75])
        print(
            f"| {name} | {q2:.0f} | {q1:.0f}–{q3:.0f} | {np.mean(a <= 10):.0%} | "
            f"{np.mean(a <= 100):.0%} |"
        )
    for other in ("id order", "random"):
        res = wilcoxon(ranks["prior"], ranks[other])
        wins = int(np.sum(np.array(ranks["prior"]) < np.array(ranks[other])))
        print(
            f"prior vs {other}: Wilcoxon signed-rank p = {res.pvalue:.2g} "
            f"(prior better in {wins} of {len(finals)})"
        )
    print("\nper signal (median prior rank): " + ", ".join(
        f"{s} {np.median(v):.0f} (n={len(v)})" for s, v in per_signal.items() if v
    ))  # fmt: skip
    print(f"\ntime: {wall:.1f} s wall, {cpu:.1f} s CPU (prior computed or read from cache)")
    print(f"load: {Path('/proc/loadavg').read_text().split()[:3]}")


if __name__ == "__main__":
    main()
