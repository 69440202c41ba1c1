"""Benchmark: CLEA features on-device (docs/clea.md holds a run's output).

    .venv/bin/python benchmarks/bench_clea.py --study ../shared/clea-study --data-dir /tmp/kuri-bench
    .venv/bin/python benchmarks/bench_clea.py --quick      # a short run of every section

Sections (``--sections``):

- ``study``: kinetic, the study's de-duplicated explorations, a fixed seeded split by
  participant (seed 0, 25 % of designers held out). Every method at d = 16; CLEA's 300-epoch
  run (epoch = one pass over the training sets, no early stopping) and the gain over the
  untrained encoder reached within the first 60 s of that same run (the first epochs of a run
  are the same whatever its length). Times are this process's CPU seconds with one torch
  thread (= wall seconds on an idle core), because the machine is shared.
- ``worker``: simulated users of the built-in kinetic library (kuri_customizer.evaluation.simulated):
  the background trainer fine-tunes on each user's first 30 explorations (logged in a store);
  held-out triplet accuracy on that user's *later* sets, before and after.
- ``modalities``: visual and auditory CLEA training time on the built-in library with
  simulated explorations.
- ``embed``: re-embedding the full library per modality (inputs cached), and the one-off input
  computation.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kuri_customizer.learning.features.data import gather_sets, index_sets, split_by_user  # noqa: E402
from kuri_customizer.learning.features.encoders import METHODS  # noqa: E402
from kuri_customizer.learning.features.inputs import InputTable, library_inputs, table_from_data  # noqa: E402
from kuri_customizer.learning.features.train import TrainConfig, train  # noqa: E402
from kuri_customizer.learning.features.triplets import triplet_accuracy, validation_triplets  # noqa: E402
from kuri_customizer.names import BehaviorRef, Modality, Signal  # noqa: E402


def kinetic_table() -> InputTable:
    from kuri_customizer.library.builtin.kinetic import KineticSource

    src = KineticSource()
    ents = src.entries()
    refs = [BehaviorRef.builtin(Modality.KINETIC, e.id) for e in ents]
    return table_from_data(
        Modality.KINETIC, refs, [src.load(e.recipe) for e in ents], version=src.version
    )


def gain_within(history: list[dict], budget: float, base: float) -> tuple[float, int]:
    """Best validation accuracy among epochs finished within ``budget`` s, and that epoch."""
    ok = [h for h in history if h["seconds"] <= budget]
    best = max(ok, key=lambda h: h["val_acc"])
    return best["val_acc"] - base, int(best["epoch"])


def section_study(study: Path, *, quick: bool, dim: int) -> None:
    table = kinetic_table()
    sets = gather_sets(source="study", modality=Modality.KINETIC, study_dir=study)
    idx = index_sets(sets, table)
    tr, va, held = split_by_user(idx.sets, val_fraction=0.25, seed=0)
    print(f"\n## Kinetic, study explorations (d = {dim})\n")
    print(f"{len(sets)} distinct kinetic presented sets (search + 3-option query); {len(tr)} train, "
          f"{len(va)} validation sets; held-out designers: {', '.join(held)}\n")  # fmt: skip
    long_epochs = 30 if quick else 300
    budget = 10.0 if quick else 60.0
    rows = []
    for method in METHODS:
        epochs = {"random": 0, "ae": 3 if quick else 10, "vae": 3 if quick else 10}.get(
            method, long_epochs
        )
        if method in ("clea+ae", "clea+vae"):
            epochs = 15 if quick else 100
        cfg = TrainConfig(Modality.KINETIC, method=method, dim=dim, epochs=epochs, seed=0,
                          patience=0, clock="cpu")  # fmt: skip
        res = train(cfg, table.x, tr, va)
        hist = res.history
        final = hist[-1]["val_acc"]
        rows.append(
            (method, epochs, res.initial_val_acc, res.val_acc, res.best_epoch, final, res.seconds)
        )
        if method == "clea":
            clea_hist, clea_base, clea_best = hist, res.initial_val_acc, res.val_acc
    print("| method | epochs | untrained | best val acc (epoch) | final val acc | CPU s |")
    print("|---|---|---|---|---|---|")
    for m, e, a0, best, be, fin, sec in rows:
        print(f"| {m} | {e} | {a0:.3f} | {best:.3f} ({be}) | {fin:.3f} | {sec:.1f} |")
    gain_full = clea_best - clea_base
    gain_budget, ep = gain_within(clea_hist, budget, clea_base)
    ratio = gain_budget / gain_full if gain_full > 0 else float("nan")
    rand = rows[0][3]
    print(f"\nCLEA gain over the untrained encoder: {long_epochs}-epoch run {gain_full:+.3f}; "
          f"within {budget:.0f} CPU s (epoch {ep}) {gain_budget:+.3f} = {100 * ratio:.1f} % of it "
          f"(target ≥ 95 %).")  # fmt: skip
    print(f"CLEA vs random held-out triplet accuracy: {clea_best:.3f} vs {rand:.3f} "
          f"(ratio {clea_best / rand:.3f}).")  # fmt: skip
    curve = [
        h for h in clea_hist if h["epoch"] in (0, 1, 2, 5, 10, 20, 50, 100, 150, 200, 250, 300)
    ]
    print(
        "\nCLEA validation curve: "
        + ", ".join(f"e{h['epoch']} {h['val_acc']:.3f} ({h['seconds']:.0f} s)" for h in curve)
    )


def simulated_sets(
    lib, modality: Modality, *, n_users: int, seed: int, searches: int, world_seed: int = 0
):  # noqa: ANN001, ANN201
    from kuri_customizer.evaluation.attributes import recipe_attributes
    from kuri_customizer.evaluation.simulated import PopulationModel, simulate_population

    refs, A, _ = recipe_attributes(lib, modality)
    model = PopulationModel.create(A.shape[1], seed=world_seed)
    pop = simulate_population(A, [r.id for r in refs], modality, model=model, n_users=n_users, seed=seed,
                              signals=[Signal.IDLE], searches_per_signal=searches, queries_per_signal=0)  # fmt: skip
    return pop.presented_sets()


def section_worker(lib, root: Path, *, quick: bool) -> None:  # noqa: ANN001
    from kuri_customizer.learning.features.pretrained import ensure_pretrained
    from kuri_customizer.learning.features.worker import BackgroundTrainer
    from kuri_customizer.store import Store

    modality = Modality.KINETIC
    n_users = 3 if quick else 8
    table = library_inputs(root, lib, modality)
    t0 = time.perf_counter()
    base = ensure_pretrained(root, lib, modality)
    print(f"\n## Background fine-tuning payoff (simulated users, builtin kinetic)\n\nstarting features: "
          f"{base.key} (self-supervised, {time.perf_counter() - t0:.0f} s to produce or load)\n")  # fmt: skip
    sets = simulated_sets(lib, modality, n_users=n_users, seed=101, searches=30)
    by_user: dict[str, list] = {}
    for s in sets:
        by_user.setdefault(s.user, []).append(s)
    trainer = BackgroundTrainer(root, lib, every=10_000, epochs=10 if quick else 30)
    before, after, swaps, n_later = [], [], 0, []
    run = int(time.time())
    with Store.open(root) as store:
        for user, us in by_user.items():
            name = f"{user.replace(':', '-')}-{run}"  # fresh people on every run
            tries, k = 0, 0
            while k < len(us) and tries < 30:  # the sets holding the user's first 30 explorations
                s = us[k]
                pid = store.log_presented(
                    name, s.signal, modality, list(s.options), context="search"
                )
                for r in s.explored:
                    store.log_try(name, pid, r)
                tries += len(s.explored)
                k += 1
            later = index_sets(us[k:], table).sets
            n_later.append(len(later))
            vtrip = validation_triplets(later, per_set=50, seed=5)
            ev = trainer.retrain(name, modality)
            before.append(triplet_accuracy(base.embed(table.x), vtrip))
            after.append(triplet_accuracy(ev.model.embed(table.x), vtrip))
            swaps += ev.swapped
    trainer.close()
    print("| user | later sets | before | after fine-tuning |")
    print("|---|---|---|---|")
    for user, n, b, a in zip(by_user, n_later, before, after, strict=True):
        print(f"| {user} | {n} | {b:.3f} | {a:.3f} |")
    print(f"\nmean held-out triplet accuracy on later sets: before {np.mean(before):.3f}, after "
          f"{np.mean(after):.3f}; improved for {sum(a > b for a, b in zip(after, before, strict=True))}/{len(before)} "
          f"users; swapped {swaps}/{len(before)}")  # fmt: skip


def section_modalities(lib, root: Path, *, quick: bool) -> None:  # noqa: ANN001
    print(
        "\n## Visual and auditory CLEA training on the built-in library (simulated explorations)\n"
    )
    print(
        "| modality | items | train sets | input cache (wall s) | CPU s / epoch | epochs | val acc untrained → best |"
    )
    print("|---|---|---|---|---|---|---|")
    for modality in (Modality.VISUAL, Modality.AUDITORY):
        if not lib.count(modality):
            print(f"| {modality.value} | 0 | - | - | - | - | library has none |")
            continue
        t0 = time.perf_counter()
        table = library_inputs(root, lib, modality)
        t_in = time.perf_counter() - t0
        sets = simulated_sets(lib, modality, n_users=8 if quick else 24, seed=7, searches=4)
        tr, va, _ = split_by_user(index_sets(sets, table).sets, seed=0)
        epochs = 2 if quick else 10
        cfg = TrainConfig(
            modality, method="clea+ae", dim=16, epochs=epochs, seed=0, patience=0, clock="cpu"
        )
        res = train(cfg, table.x, tr, va)
        print(f"| {modality.value} | {len(table.refs)} | {len(tr)} | {t_in:.1f} | {res.seconds / epochs:.2f} | "
              f"{epochs} | {res.initial_val_acc:.3f} → {res.val_acc:.3f} |")  # fmt: skip


def section_embed(lib, root: Path, *, quick: bool) -> None:  # noqa: ANN001
    from kuri_customizer.learning.features import embeddings as emb
    from kuri_customizer.learning.features.encoders import make_net
    from kuri_customizer.learning.features.models import save_model

    print("\n## Re-embedding the full library (inputs cached; d = 16)\n")
    print("| modality | items | median wall s | median CPU s | runs | target |")
    print("|---|---|---|---|---|---|")
    for modality, target in (
        (Modality.KINETIC, 20),
        (Modality.AUDITORY, 20),
        (Modality.VISUAL, 60),
    ):
        if not lib.count(modality):
            print(f"| {modality.value} | 0 | - | - | - | {target} s |")
            continue
        t0, c0 = time.perf_counter(), time.process_time()
        library_inputs(root, lib, modality)
        t_in, c_in = time.perf_counter() - t0, time.process_time() - c0
        walls, cpus = [], []
        for k in range(1 if quick else 3):
            name = f"bench.{modality.value}.all.clea.d16"
            model = save_model(root, make_net(modality, 16, "clea", seed=k), {"name": name})
            emb.clear_memory_cache()
            t0, c0 = time.perf_counter(), time.process_time()
            emb.library_embeddings(root, lib, modality, model)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        print(
            f"| {modality.value} | {lib.count(modality)} | {statistics.median(walls):.2f} | "
            f"{statistics.median(cpus):.2f} | {len(walls)} | ≤ {target} s |"
        )
        print(
            f"|   (inputs, {'cached' if t_in < 5 else 'first time'}) | | {t_in:.1f} | {c_in:.1f} | 1 | |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, default=REPO.parent / "shared" / "clea-study")
    ap.add_argument(
        "--data-dir", type=Path, default=None, help="data dir with (or for) the built library"
    )
    ap.add_argument("--sections", default="study,worker,modalities,embed")
    ap.add_argument("--dim", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    sections = set(args.sections.split(","))
    print(
        f"# bench_clea ({'quick' if args.quick else 'full'}; torch {torch.__version__}, {args.threads} thread(s))"
    )
    if "study" in sections:
        section_study(args.study, quick=args.quick, dim=args.dim)
    if sections & {"worker", "modalities", "embed"}:
        from kuri_customizer.library import open_library

        tmp = None
        if args.data_dir is None:
            tmp = tempfile.TemporaryDirectory(prefix="kuri-bench-")
            args.data_dir = Path(tmp.name)
        lib = open_library(args.data_dir, build=True, progress=False)
        if "embed" in sections:
            section_embed(lib, args.data_dir, quick=args.quick)
        if "worker" in sections:
            section_worker(lib, args.data_dir, quick=args.quick)
        if "modalities" in sections:
            section_modalities(lib, args.data_dir, quick=args.quick)


if __name__ == "__main__":
    main()
