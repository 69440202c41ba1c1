"""The suggester's blend weights, chosen on the study's designers with grouped folds.

    .venv/bin/python benchmarks/bench_find_blend.py [--data-dir D] [--study ../shared/clea-study]
        [--blend .1,.3,.5,1] [--with-tries 0,1] [--half 3,10,30]

The grid PRIOR_BLEND × POPULATION_WITH_TRIES × EVIDENCE_HALF (``learning/preference/suggest.py``); for
every setting the find task's replay (:func:`kuri_customizer.evaluation.find.run_find`: real
kinetic designers, the app's suggester with the signal prior, every k, 3 seeded draws) of
``default`` and ``fresh``. Then, for each of the 6 grouped folds, the setting with the lowest
mean log find-rank of ``default`` over the **other** folds' rows (every k and draw) is scored on
the fold's own cases (a designer never chooses their own setting). Prints, for ``default``:
the median [q1–q3] · top-100 share per k for the old weights (.1, 0, 3), the cross-validated
choice and the shipped weights; each fold's choice; and, on the cases that have any evidence,
the same cases' median at k = 0 → 1 → all with Wilcoxon p (0 vs 1, 0 vs all). CPU and wall.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

REPO = Path(__file__).resolve().parent.parent
BEFORE = (0.1, 0.0, 3.0)


def _floats(text: str, flag: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"{flag}: expected numbers separated by commas, got {text!r}") from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=None)
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    ap.add_argument("--blend", default=".1,.3,.5,1")
    ap.add_argument("--with-tries", default="0,1")
    ap.add_argument("--half", default="3,10,30")
    args = ap.parse_args()
    import torch
    from scipy.stats import wilcoxon

    torch.set_num_threads(1)
    from kuri_customizer import paths
    from kuri_customizer.evaluation.find import FindResult, FindSettings, run_find
    from kuri_customizer.evaluation.find_data import study_find_data
    from kuri_customizer.evaluation.find_report import case_ranks, summarize
    from kuri_customizer.evaluation.find_task import _study_table
    from kuri_customizer.learning.preference import suggest
    from kuri_customizer.library import open_library
    from kuri_customizer.library.build import write_records
    from kuri_customizer.names import BUILTIN, Modality

    if not (args.study / "exploration" / "plays_and_options.csv").is_file():
        raise SystemExit(f"--study {args.study}: the study's data are not there")
    grid = list(itertools.product(_floats(args.blend, "--blend"),
                                  _floats(args.with_tries, "--with-tries"),
                                  _floats(args.half, "--half")))  # fmt: skip
    shipped = (suggest.PRIOR_BLEND, suggest.POPULATION_WITH_TRIES, suggest.EVIDENCE_HALF)
    for extra in (BEFORE, shipped):
        if extra not in grid:
            grid.append(extra)
    c0, w0 = time.process_time(), time.perf_counter()
    home = paths.data_dir(args.data_dir)
    lib = open_library(home, build=False, progress=False)
    if lib.count(Modality.KINETIC, collection=BUILTIN) == 0:
        write_records(lib, lib.source(Modality.KINETIC))
    data = study_find_data(lib, _study_table(home, lib, Modality.KINETIC), args.study,
                           Modality.KINETIC)  # fmt: skip
    s = FindSettings(methods=("default", "fresh"))
    rows: dict[tuple[float, float, float], list[dict]] = {}
    try:
        for g in grid:
            suggest.PRIOR_BLEND, suggest.POPULATION_WITH_TRIES, suggest.EVIDENCE_HALF = g
            res = run_find(data, s, lib=lib, cache_dir=paths.cache_dir(home) / "find-rank",
                           data_dir=home)  # fmt: skip
            rows[g] = res.rows
            print(f"setting {g}: {len(res.rows)} rows, {time.process_time() - c0:.0f} CPU s",
                  flush=True)  # fmt: skip
    finally:
        suggest.PRIOR_BLEND, suggest.POPULATION_WITH_TRIES, suggest.EVIDENCE_HALF = shipped
        lib.close()

    def loss(rs: list[dict]) -> float:
        return float(np.mean([np.log(r["rank"]) for r in rs])) if rs else float("inf")

    folds = sorted({int(r["fold"]) for r in rows[shipped]})
    chosen, cv_rows = {}, []
    for f in folds:
        best = min(grid, key=lambda g: loss([r for r in rows[g]
                                             if r["method"] == "default" and r["fold"] != f]))  # fmt: skip
        chosen[f] = best
        cv_rows += [r for r in rows[best] if r["method"] == "default" and r["fold"] == f]
    in_sample = {g: loss([r for r in rows[g] if r["method"] == "default"]) for g in grid}

    def table(label: str, rs: list[dict]) -> None:
        res = FindResult("study", Modality.KINETIC, s, rows=rs)
        cells = []
        for r in summarize(res):
            if r["method"] == "default" and r["subset"] == "all":
                cells.append(f"k = {r['k']} (n {r['n']}): {r['median']:.0f} "
                             f"[{r['q1']:.0f}–{r['q3']:.0f}] · {r['top100']:.2f}")  # fmt: skip
        print(f"{label}: " + " | ".join(cells))

    print("\n`default`, median [q1–q3] · top 100 per k")
    table(f"before {BEFORE}", [r for r in rows[BEFORE] if r["method"] == "default"])
    table("grouped-fold choice (cross-validated)", cv_rows)
    table(f"shipped {shipped}, all folds", [r for r in rows[shipped] if r["method"] == "default"])
    print("folds' choices (PRIOR_BLEND, POPULATION_WITH_TRIES, EVIDENCE_HALF): "
          + ", ".join(f"fold {f}: {g}" for f, g in chosen.items()))  # fmt: skip
    print("in-sample mean log find-rank, best five: " + ", ".join(
        f"{g} {v:.4f}" for g, v in sorted(in_sample.items(), key=lambda kv: kv[1])[:5]))  # fmt: skip

    print("\nsame cases (those with any evidence): median at k = 0 → 1 → all")
    for label, g, method in ((f"default before {BEFORE}", BEFORE, "default"),
                             (f"default shipped {shipped}", shipped, "default"),
                             (f"fresh shipped {shipped}", shipped, "fresh")):  # fmt: skip
        cr = case_ranks(rows[g])
        at = {k: cr.get((method, k), {}) for k in ("0", "1", "all")}
        cases = sorted(set(at["all"]))
        r0 = np.array([at["0"][c]["rank"] for c in cases])
        r1c = [c for c in cases if c in at["1"]]
        r1 = np.array([at["1"][c]["rank"] for c in r1c])
        r01 = np.array([at["0"][c]["rank"] for c in r1c])
        ra = np.array([at["all"][c]["rank"] for c in cases])
        p1 = float(wilcoxon(r01, r1).pvalue) if np.any(r01 != r1) else 1.0
        pa = float(wilcoxon(r0, ra).pvalue) if np.any(r0 != ra) else 1.0
        print(f"{label}: {np.median(r0):.0f} → {np.median(r1):.0f} → {np.median(ra):.0f} "
              f"(n {len(cases)}; better than at k = 0: {int(np.sum(r1 < r01))} at k = 1, "
              f"{int(np.sum(ra < r0))} at all; Wilcoxon p {p1:.2g} / {pa:.2g})")  # fmt: skip
    print(f"\n{len(grid)} settings; CPU {time.process_time() - c0:.0f} s, "
          f"wall {time.perf_counter() - w0:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
