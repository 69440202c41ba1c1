"""Benchmark: the evaluation's training budgets, and why untrained triplet accuracy is < .5.

    .venv/bin/python benchmarks/bench_training.py --study ../shared/clea-study
    .venv/bin/python benchmarks/bench_training.py --study ../shared/clea-study --sections why

Kinetic, the study's de-duplicated explorations, the evaluation's split (seed 0, 25 % of the
designers held out). One torch thread. CPU seconds are this process's; wall beside them.

Sections (``--sections``):

- ``budgets``: every learned method at d = 8 under the evaluation's default budget
  (``evaluation.features.TrainSettings()``: epochs, weights after the whole budget) and under the
  previous default (300 epochs, patience 50, best held-out triplet accuracy kept, a 60 s wall
  cap): optimizer steps, kept epoch, held-out designers' triplet accuracy, CPU and wall time.
- ``sim``: visual and auditory encoders (no study assets here): every learned method at d = 8
  under the default budget, trained on the full-size simulated designers' sets (24 × 4 × 8) of
  a seeded ``--sim-items`` subset of the built-in library, optionally only ``--max-steps``
  steps: CPU s per step, and the steps and CPU s of the default budget on the whole built-in
  library (ae / vae: steps scale with the number of items; triplet methods: with the sets).
- ``why``: how alike the items of a presented set are — mean squared distance between two
  explored items, two ignored items, and an explored and an ignored one — under the untrained
  encoder (d = 8 and 128), the raw inputs and the bag of tags, and the triplet accuracy of each
  orientation (anchor and positive explored / ignored).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kuri_customizer.evaluation.features import TrainSettings, learned_features  # noqa: E402
from kuri_customizer.learning.features.data import gather_sets, index_sets, split_by_user  # noqa: E402
from kuri_customizer.learning.features.encoders import make_net  # noqa: E402
from kuri_customizer.learning.features.inputs import InputTable, table_from_data  # noqa: E402
from kuri_customizer.learning.features.train import TrainConfig, train  # noqa: E402
from kuri_customizer.learning.features.triplets import IndexedSet  # noqa: E402
from kuri_customizer.names import BehaviorRef, Modality  # noqa: E402


def kinetic_table() -> tuple[InputTable, list[tuple[str, ...]]]:
    from kuri_customizer.library.builtin.kinetic import KineticSource

    src = KineticSource()
    ents = src.entries()
    refs = [BehaviorRef.builtin(Modality.KINETIC, e.id) for e in ents]
    table = table_from_data(
        Modality.KINETIC, refs, [src.load(e.recipe) for e in ents], version=src.version
    )
    return table, [tuple(e.tags) for e in ents]


def study_split(study: Path, table: InputTable) -> tuple[list[IndexedSet], list[IndexedSet]]:
    sets = gather_sets(source="study", modality=Modality.KINETIC, study_dir=study)
    tr, va, _ = split_by_user(index_sets(sets, table).sets, val_fraction=0.25, seed=0)
    return tr, va


def section_budgets(table: InputTable, tr: list, va: list) -> None:
    new = TrainSettings()
    print("\n## Training budgets, kinetic study, d = 8 (held-out designers' triplet accuracy)\n")
    print(f"new default: triplet methods {new.epochs} epochs, ae/vae {new.recon_epochs} epochs, "
          f"weights after the budget ({new.selection}); previous: triplet methods up to 300 "
          "epochs, patience 50, best validation epoch kept, 60 s wall cap; ae/vae 8 epochs\n")  # fmt: skip
    print("| method | budget | steps | kept epoch | val acc (untrained) | CPU s | wall s |")
    print("|---|---|---|---|---|---|---|")
    tot = {"new": 0.0, "previous": 0.0}
    for method in ("ae", "vae", "clea", "clea+ae", "clea+vae"):
        triplet = method.startswith("clea")
        # ae/vae: the same 8 epochs before and now (only the wall cap is gone): run once
        for name in ("new", "previous") if triplet else ("new",):
            c0, w0 = time.process_time(), time.perf_counter()
            if name == "new":
                _, info = learned_features(Modality.KINETIC, table.x, tr, va, method=method, dim=8,
                                           settings=new)  # fmt: skip
                steps, kept, acc, acc0 = (info["steps"], info["best_epoch"],
                                          info["val_triplet_acc"], info["initial_val_triplet_acc"])  # fmt: skip
            else:
                cfg = TrainConfig(Modality.KINETIC, method=method, dim=8,
                                  epochs=300 if triplet else 8, patience=50, selection="val",
                                  max_seconds=60.0, clock="wall")  # fmt: skip
                res = train(cfg, table.x, tr, va)
                steps, kept, acc, acc0 = res.steps, res.best_epoch, res.val_acc, res.initial_val_acc
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            tot[name] += cpu
            print(f"| {method} | {name} | {steps} | {kept} | {acc:.3f} ({acc0:.3f}) | "
                  f"{cpu:.1f} | {wall:.1f} |", flush=True)  # fmt: skip
    print(f"\nCPU in all (triplet methods' previous runs; ae/vae once): new {tot['new']:.0f} s, "
          f"previous {tot['previous']:.0f} s")  # fmt: skip


def _pair_stats(f: np.ndarray, sets: list[IndexedSet]) -> tuple[float, float, float]:
    """Mean squared distance ex–ex, ig–ig, ex–ig over the sets (each set weighs the same)."""
    ee, ii, ei = [], [], []
    for s in sets:
        e, g = f[s.explored], f[s.ignored]
        d_eg = ((e[:, None] - g[None]) ** 2).sum(-1)
        ei.append(d_eg.mean())
        if len(e) > 1:
            d = ((e[:, None] - e[None]) ** 2).sum(-1)
            ee.append(d[np.triu_indices(len(e), 1)].mean())
        if len(g) > 1:
            d = ((g[:, None] - g[None]) ** 2).sum(-1)
            ii.append(d[np.triu_indices(len(g), 1)].mean())
    return float(np.mean(ee)), float(np.mean(ii)), float(np.mean(ei))


def _orientation_acc(f: np.ndarray, sets: list[IndexedSet], seed: int = 7) -> tuple[float, float]:
    """Triplet accuracy with anchor+positive explored (neg. ignored), and the other way round."""
    rng = np.random.default_rng(seed)
    out = []
    for same_side in ("explored", "ignored"):
        ok = []
        for s in sets:
            same = s.explored if same_side == "explored" else s.ignored
            other = s.ignored if same_side == "explored" else s.explored
            if len(same) < 2:
                continue
            for _ in range(20):
                a, p = rng.choice(same, 2, replace=False)
                n = rng.choice(other)
                dp, dn = ((f[a] - f[p]) ** 2).sum(), ((f[a] - f[n]) ** 2).sum()
                ok.append(1.0 if dp < dn else 0.5 if dp == dn else 0.0)
        out.append(float(np.mean(ok)))
    return out[0], out[1]


def section_why(table: InputTable, tags: list[tuple[str, ...]], tr: list, va: list) -> None:
    from kuri_customizer.learning.features.tagfeatures import tag_features

    x = np.asarray(table.x, dtype=np.float32)
    spaces = {}
    for d in (8, 128):
        net = make_net(Modality.KINETIC, d, "clea", seed=0)
        spaces[f"untrained encoder d={d}"] = net.embed(torch.as_tensor(x)).numpy()
    spaces["raw inputs (50×3)"] = x.reshape(len(x), -1)
    spaces["bag of tags"] = tag_features(tags, min_count=1)[0]
    n_ex = np.mean([len(s.explored) for s in va + tr])
    n_ig = np.mean([len(s.ignored) for s in va + tr])
    print("\n## Why untrained triplet accuracy is below .5 (kinetic study sets)\n")
    print(f"{len(tr)} training + {len(va)} held-out sets; {n_ex:.1f} explored and {n_ig:.1f} "
          "ignored items per set on average. Distances are mean squared Euclidean, divided by "
          "the ex–ig mean (so ex–ig = 1).\n")  # fmt: skip
    print("| space | sets | ex–ex | ig–ig | ex–ig | acc (a,p explored) | acc (a,p ignored) |")
    print("|---|---|---|---|---|---|---|")
    for name, f in spaces.items():
        for label, sets in (("held-out", va), ("all", tr + va)):
            ee, ii, ei = _pair_stats(f, sets)
            a_ex, a_ig = _orientation_acc(f, sets)
            print(f"| {name} | {label} | {ee / ei:.3f} | {ii / ei:.3f} | 1 | {a_ex:.3f} | "
                  f"{a_ig:.3f} |", flush=True)  # fmt: skip


def section_sim(modalities: list[str], n_items: int, max_steps: int | None) -> None:
    import math
    from dataclasses import replace

    from kuri_customizer.cli.common import resolve_data_dir
    from kuri_customizer.evaluation import datasets, runner
    from kuri_customizer.library import open_library
    from kuri_customizer.names import BUILTIN

    data_dir = resolve_data_dir(None)
    lib = open_library(data_dir, build=False, progress=False)
    new = replace(TrainSettings(), max_steps=max_steps)
    per = TrainConfig(Modality.KINETIC).triplets_per_set
    print(f"\n## Default budgets on simulated designers (d = 8, {n_items}-item subsets; "
          f"{max_steps or 'all'} steps measured)\n")  # fmt: skip
    print("| modality | method | items (library) | sets | steps run | CPU s/step | CPU s | "
          "wall s | default-budget steps, whole library | est. CPU s at the default budget |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in modalities:
        m = Modality(name)
        n_lib = len(lib.refs(m, collection=BUILTIN))
        c0 = time.process_time()
        table = runner._simulated_table(data_dir, lib, m, n_items, False)
        ds = datasets.simulated_dataset(lib, table, m, seed=0)
        print(f"<!-- {name}: inputs + population {time.process_time() - c0:.1f} CPU s -->")
        for method in ("clea", "ae", "vae", "clea+ae", "clea+vae"):
            c0, w0 = time.process_time(), time.perf_counter()
            _, info = learned_features(m, ds.x, ds.train_sets, ds.val_sets, method=method, dim=8,
                                       settings=new)  # fmt: skip
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            steps = max(1, int(info["steps"]))
            if method.startswith("clea"):
                full = new.epochs * math.ceil(len(ds.train_sets) * per / 128)
            else:
                full = new.recon_epochs * math.ceil(n_lib / 128)
            print(f"| {name} | {method} | {len(ds.x)} ({n_lib}) | {len(ds.train_sets)} | {steps} | "
                  f"{cpu / steps:.2f} | {cpu:.1f} | {wall:.1f} | {full} | "
                  f"{cpu / steps * full:.0f} |", flush=True)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    ap.add_argument("--sections", default="why,budgets")
    ap.add_argument("--modalities", default="visual,auditory", help="for --sections sim")
    ap.add_argument("--sim-items", type=int, default=200, help="for --sections sim")
    ap.add_argument("--max-steps", type=int, default=None, help="for --sections sim")
    args = ap.parse_args()
    torch.set_num_threads(1)
    secs = args.sections.split(",")
    if "sim" in secs:
        section_sim(args.modalities.split(","), args.sim_items, args.max_steps)
        if secs == ["sim"]:
            return
    table, tags = kinetic_table()
    tr, va = study_split(args.study, table)
    if "why" in secs:
        section_why(table, tags, tr, va)
    if "budgets" in secs:
        section_budgets(table, tr, va)


if __name__ == "__main__":
    main()
