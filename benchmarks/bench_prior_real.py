"""The fresh-install cold start on the study's real designers: k = 0 rank of their finals.

    .venv/bin/python benchmarks/bench_prior_real.py [--data-dir D] [--study ../shared/clea-study]

For every designer × signal with a final kinetic movement (``final_signals.csv``, −2 = none;
the built-in kinetic library uses the study's ids), the final's rank among the 2,125
movements under (a) the signal-semantics prior a fresh install has
(:func:`kuri_customizer.learning.preference.priors.default_prior`, no study data: the population part is
off), (b) id order, (c) a seeded random order (mean rank over 20 seeds). Ranks are mid-ranks
over ties (1 = first). Paired Wilcoxon signed-rank tests (two-sided) of (a) against (b) and
(c), over cases and over designers (per-designer mean rank). Prints medians, quartiles,
top-10/top-100 shares, the per-signal medians and the CPU time.

Then a check on people the signal vocabulary was never looked at for: study 2's 14 kinetic
ranking participants (``ranking/results``; the pilot ``0idle.csv`` left out) — the rank of
each one's favorite (trial 9's top item) under the prior, and the share of their within-trial
preference pairs (10 per trial) the prior orders the same way (ties count half).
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
    from kuri_customizer.learning.preference.priors import SignalPrior
    from kuri_customizer.learning.study import load_final_signals
    from kuri_customizer.library import open_library
    from kuri_customizer.library.build import write_records
    from kuri_customizer.names import BUILTIN, SIGNALS, Modality

    if not (args.study / "exploration" / "final_signals.csv").is_file():
        raise SystemExit(f"study data not found at {args.study}")
    root = args.data_dir or Path(tempfile.mkdtemp(prefix="kuri-prior-"))
    lib = open_library(root, build=False, progress=False)
    if lib.count(Modality.KINETIC, collection=BUILTIN) == 0:  # kinetic records are all it needs
        write_records(lib, lib.source(Modality.KINETIC))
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
    fav, agree = _study2(args.study, prior, lib)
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
    pids = [f.pid for f in finals]
    people = sorted(set(pids))
    per = {
        name: np.array(
            [np.mean([r for r, q in zip(rs, pids, strict=True) if q == p]) for p in people]
        )
        for name, rs in ranks.items()
    }
    for other in ("id order", "random"):
        res = wilcoxon(ranks["prior"], ranks[other])
        wins = int(np.sum(np.array(ranks["prior"]) < np.array(ranks[other])))
        pres = wilcoxon(per["prior"], per[other])
        pwins = int(np.sum(per["prior"] < per[other]))
        print(
            f"prior vs {other}: over cases Wilcoxon p = {res.pvalue:.2g} "
            f"(prior better in {wins} of {len(finals)}); over designers p = {pres.pvalue:.2g} "
            f"(better for {pwins} of {len(people)}; median of means {np.median(per['prior']):.0f}"
            f" vs {np.median(per[other]):.0f})"
        )
    print("\nper signal (median prior rank): " + ", ".join(
        f"{s} {np.median(v):.0f} (n={len(v)})" for s, v in per_signal.items() if v
    ))  # fmt: skip
    if fav:
        from scipy.stats import binomtest

        above = sum(a > 0.5 for a in agree)
        print(
            f"\nstudy 2, kinetic ranking participants ({len(fav)}): favorite's prior rank median "
            f"{np.median(fav):.0f} [{np.percentile(fav, 25):.0f}–{np.percentile(fav, 75):.0f}], "
            f"top 100 {np.mean(np.array(fav) <= 100):.0%}; pairs ordered as they ranked: mean "
            f"{np.mean(agree):.3f} per participant, above .5 for {above} of {len(agree)} "
            f"(sign test p = {binomtest(above, len(agree)).pvalue:.2g})"
        )
    print(f"\ntime: {wall:.1f} s wall, {cpu:.1f} s CPU (prior computed or read from cache)")
    print(f"load: {Path('/proc/loadavg').read_text().split()[:3]}")


def _study2(study: Path, prior: object, lib: object) -> tuple[list[float], list[float]]:
    """Per study-2 kinetic participant: the favorite's prior rank, and pair agreement."""
    import csv

    from kuri_customizer.names import Modality, parse_signal

    fav: list[float] = []
    agree: list[float] = []
    for path in sorted((study / "ranking" / "results").glob("*.csv")):
        if path.name == "0idle.csv":
            continue
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        if not rows or rows[0].get("modality") != "kinetic":
            continue
        p = prior.prior(parse_signal(rows[0]["signal"]), Modality.KINETIC)  # type: ignore[attr-defined]
        index = {r.id: i for i, r in enumerate(p.refs)}
        ranks = rankdata(-p.scores, method="average")
        last = [r for r in rows if r["trial"] == "9"]
        best = max(last, key=lambda r: int(r["rank"]))
        fav.append(float(ranks[index[int(best["id"])]]))
        hits: list[float] = []
        for t in {r["trial"] for r in rows}:
            trial = [r for r in rows if r["trial"] == t]
            for a in trial:
                for b in trial:
                    if int(a["rank"]) > int(b["rank"]):
                        sa = p.scores[index[int(a["id"])]]
                        sb = p.scores[index[int(b["id"])]]
                        hits.append(1.0 if sa > sb else 0.5 if sa == sb else 0.0)
        agree.append(float(np.mean(hits)))
    return fav, agree


if __name__ == "__main__":
    main()
