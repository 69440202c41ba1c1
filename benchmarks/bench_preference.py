"""Preference learning benchmark: posterior accuracy and speed, query selection, suggestions.

    .venv/bin/python benchmarks/bench_preference.py --quick     # ~3 min on 2 cores
    .venv/bin/python benchmarks/bench_preference.py             # full: more seeds, bigger gold

Sections (medians over seeds; times are wall-clock per call, one BLAS thread):
1. Alignment (mean cosine of posterior samples with the true w, Sadigh 2017 / Bıyık 2019)
   after 100 simulated 3-option + "none of these" queries, noiseless and Boltzmann (β = the
   model's β) users, unit-norm Gaussian features, d = 8, 32, 128: ours (waste-free SMC +
   Gaussian-coordinate MALA) vs classic resample-move (the baseline, same run), vs the CLEA
   reference's 10,000 fixed prior samples, and at d = 128 vs a gold standard (2,000 long
   MALA chains, ≥ 100k effective samples in the full run); update time per answer, and (1b)
   split by kind: a plain reweight vs one or more resample-moves; (1c) at d = 128 the
   app's answer path, where an update that tempers in several rounds runs one resample-move
   and settles the rest after the answer, against the same runs undeferred (the posteriors
   after settling are checked identical).
2. Exploratory actions as weak evidence (tries from a 20-item list), weights 0 / .1 / .3 / 1.
3. Query selection time on a 6,000-item library, and its IG vs random triples.
4. Suggestion refresh (log an answer in a real SQLite store → sync → top-5), and the same
   followed by the next quick choice's options, p50 / p95.
5. First suggestion on a fresh install: a new data dir holding only the built library (no
   models, no caches), ``kuri-customizer suggest`` in a new process, per modality and for all
   three; wall and CPU time (``--library-home`` reuses a built library).
6. The same refresh on the real built-in library with the app's features and prior.
7. A search's order: ``tiebreak`` (default) vs ``blend``, for a simulated user who prefers a
   timbre and searches a kind of sound: in the top 10, the share with the preferred timbre and
   the share that is the searched kind.
8. (not in the default run: ``--sections 8``) Cheaper SMC schedules at d = 128 against the
   gold standard: the shipped one, resampling at ESS < .3 N instead of .5 N, and tempering to
   ESS .2 N; CPU per update, updates with two or more resample-moves, and ours / gold.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kuri_customizer.learning.preference.queries import information_gain, select_query  # noqa: E402
from kuri_customizer.learning.preference.rewards._threads import single_blas_thread  # noqa: E402
from kuri_customizer.learning.preference.rewards.evidence import (  # noqa: E402
    ChoiceEvidence,
    ExplorationEvidence,
    FactorTable,
    factors_of,
    logsumexp_rows,
)
from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward  # noqa: E402
from kuri_customizer.learning.preference.rewards.mcmc import (  # noqa: E402
    gold_standard_alignment,
    sample_unit_ball,
)

BETA = 20.0


def unit_rows(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    f = rng.standard_normal((n, d))
    return f / np.linalg.norm(f, axis=1, keepdims=True)


def answer(r: np.ndarray, rng: np.random.Generator, noisy: bool) -> int:
    """Index into options + none (last) for true rewards r (k,)."""
    full = np.append(r, -r.mean())
    if not noisy:
        return int(np.argmax(full))
    p = np.exp(BETA * (full - full.max()))
    return int(rng.choice(full.size, p=p / p.sum()))


def fixed_sample_alignment(
    table: FactorTable, w_true: np.ndarray, rng: np.random.Generator
) -> float:
    """The reference: 10,000 fixed prior samples, importance-weighted (log space here)."""
    w = sample_unit_ball(10_000, table.dim, rng)
    ll = table.log_likelihood(w, beta=BETA)
    wt = np.exp(ll - logsumexp_rows(ll, axis=0))
    cos = (w @ w_true) / np.linalg.norm(w, axis=1)
    return float(wt @ cos)


CLASSIC = {"n_particles": 512, "chain_length": 1, "n_moves": 6}
"""The baseline: classic resample-move (every particle moved 6 times after each resampling)."""


def run_alignment(
    d: int,
    seed: int,
    noisy: bool,
    *,
    n_queries: int = 100,
    model_kw: dict | None = None,
    settle: list[float] | None = None,
):
    """One simulated user's 100 answers. With ``settle`` (a list), each update is the app's
    answer path — one resample-move at most (``max_moves=1``) — and the CPU seconds of each
    ``settle()`` that finishes a deferred update (after the answer, in the app) go there."""
    rng = np.random.default_rng(seed)
    feats = unit_rows(rng, 2000, d)
    w_true = unit_rows(rng, 1, d)[0]
    model = LinearBayesReward(
        d, rng=np.random.default_rng(seed + 1000), beta=BETA, **(model_kw or {})
    )
    table = FactorTable(d)
    times, cpu, curve, moves = [], [], [], []
    for _ in range(n_queries):
        idx = rng.choice(2000, 3, replace=False)
        c = answer(feats[idx] @ w_true, rng, noisy)
        ev = ChoiceEvidence(feats[idx], None if c == 3 else c)
        table.extend(factors_of(ev))
        before = model.n_resamples
        t, c0 = time.perf_counter(), time.process_time()
        model.update(ev, max_moves=None if settle is None else 1)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c0)
        moves.append(model.n_resamples - before)  # 0: a plain reweight
        if settle is not None and model.pending:
            moves[-1] = 2  # deferred: the rest of a tempered update comes after the answer
            c0 = time.process_time()
            model.settle()
            settle.append(time.process_time() - c0)
        curve.append(model.alignment(w_true))
    finite = bool(np.all(np.isfinite(curve)) and np.all(np.isfinite(model.samples)))
    ref = fixed_sample_alignment(table, w_true, np.random.default_rng(seed + 2000))
    return (model, table, w_true, np.array(times), np.array(cpu), np.array(curve), ref, finite,
            np.array(moves))  # fmt: skip


def print_update_kinds(by_kind: dict[tuple[int, str], list[tuple[np.ndarray, ...]]]) -> None:
    """Section 1's update times (ours) split by what the update did: a plain reweight (no
    resampling), one resample-move (MALA chains), or several (tempered in steps)."""
    print("\n### 1b. ours: ms per update by kind (wall; 'cpu' = process CPU), all seeds")
    print(
        f"{'d':>4} {'user':>9} {'kind':>16} {'n':>4} {'share':>6} {'median':>7} {'p95':>6} "
        f"{'max':>6} {'cpu med':>7} {'cpu p95':>7} {'cpu max':>7}"
    )
    for (d, user), runs in by_kind.items():
        t = np.concatenate([r[0] for r in runs]) * 1e3
        c = np.concatenate([r[1] for r in runs]) * 1e3
        m = np.concatenate([r[2] for r in runs])
        for kind, sel in (("reweight", m == 0), ("1 resample-move", m == 1),
                          ("2+ resample-move", m >= 2)):  # fmt: skip
            if not sel.any():
                continue
            print(
                f"{d:>4} {user:>9} {kind:>16} {int(sel.sum()):>4} {sel.mean():6.2f} "
                f"{np.median(t[sel]):7.2f} {np.percentile(t[sel], 95):6.2f} {t[sel].max():6.1f} "
                f"{np.median(c[sel]):7.2f} {np.percentile(c[sel], 95):7.2f} {c[sel].max():7.1f}"
            )


def section_alignment(seeds: list[int], gold_cfg: dict[str, int]) -> None:
    print("\n## 1. Alignment after 100 queries (3 options + none), β = 20, unit-norm features")
    print("##    ours: waste-free SMC (N = 768, 128 chains of 6); classic: resample-move (N = 512,")
    print("##    6 moves per particle, the previous default); times: ms per update, wall clock")
    print(
        f"{'d':>4} {'user':>9} {'ours':>6} {'classic':>7} {'10k fixed':>9} {'gold':>6} "
        f"{'ours/gold':>9} {'cls/gold':>8} {'upd med':>7} {'mean':>6} {'p95':>6} {'max':>6} "
        f"{'cpu mean':>8} {'cls mean':>8} {'cls p95':>7} {'speed-up':>8} {'align@10':>8} "
        f"{'finite':>6}"
    )
    by_kind: dict[tuple[int, str], list[tuple[np.ndarray, ...]]] = {}
    for d in (8, 32, 128):
        for noisy in (False, True):
            rows = []
            for seed in seeds:
                model, table, w_true, times, cpu, curve, ref, finite, moves = run_alignment(
                    d, seed, noisy
                )
                by_kind.setdefault((d, "noisy" if noisy else "noiseless"), []).append(
                    (times, cpu, moves)
                )
                cls = run_alignment(d, seed, noisy, model_kw=CLASSIC)
                gold = float("nan")
                gold_info = ""
                if d == 128:
                    g = gold_standard_alignment(
                        table, w_true, beta=BETA, rng=np.random.default_rng(seed + 3000), **gold_cfg
                    )
                    gold = g.alignment
                    gold_info = f"(gold ESS {g.effective_samples:,.0f}, tau {g.tau:.1f}, acc {g.accept_rate:.2f})"
                rows.append(
                    {
                        "ours": curve[-1],
                        "classic": cls[5][-1],
                        "ref": ref,
                        "gold": gold,
                        "t": times,
                        "cpu": cpu,
                        "cls_t": cls[3],
                        "at10": curve[9],
                        "finite": finite and cls[7],
                        "info": gold_info,
                    }
                )

            def med(key: str, rows: list[dict] = rows) -> float:
                return float(np.median([r[key] for r in rows]))

            ratio = np.median([r["ours"] / r["gold"] for r in rows]) if d == 128 else np.nan
            cls_ratio = np.median([r["classic"] / r["gold"] for r in rows]) if d == 128 else np.nan
            t = np.concatenate([r["t"] for r in rows]) * 1e3
            c = np.concatenate([r["cpu"] for r in rows]) * 1e3
            ct = np.concatenate([r["cls_t"] for r in rows]) * 1e3
            print(
                f"{d:>4} {'noisy' if noisy else 'noiseless':>9} {med('ours'):6.3f} "
                f"{med('classic'):7.3f} {med('ref'):9.3f} {med('gold'):6.3f} {ratio:9.3f} "
                f"{cls_ratio:8.3f} {np.median(t):7.2f} {np.mean(t):6.2f} "
                f"{np.percentile(t, 95):6.2f} {t.max():6.1f} {np.mean(c):8.2f} "
                f"{np.mean(ct):8.2f} {np.percentile(ct, 95):7.2f} {np.mean(ct) / np.mean(t):7.1f}x "
                f"{med('at10'):8.3f} {str(all(r['finite'] for r in rows)):>6}"
            )
            for r in rows:
                if r["info"]:
                    print(f"       {r['info']}")
    print_update_kinds(by_kind)
    print_answer_path(seeds)


def print_answer_path(seeds: list[int]) -> None:
    """Section 1c: d = 128 updates as the app runs them on an answer's path — an update
    that tempers in several rounds runs one resample-move and leaves the rest for after the
    answer (``Suggester.batch``) — and the same runs undeferred, alternating per seed."""
    print("\n### 1c. d = 128, CPU ms per update on an answer's path: undeferred vs the app's")
    print("###     (one resample-move at most; 'settle' = the rest, after the answer is shown)")
    print(
        f"{'user':>9} {'way':>10} {'n':>4} {'median':>7} {'p95':>6} {'max':>6} "
        f"{'2+ rounds':>9} {'their max':>9} {'settle med':>10} {'settle max':>10} {'same':>5}"
    )
    for noisy in (False, True):
        cpu: dict[str, list[np.ndarray]] = {"undeferred": [], "app": []}
        moves: dict[str, list[np.ndarray]] = {"undeferred": [], "app": []}
        settle: list[float] = []
        same = True
        for seed in seeds:
            whole = run_alignment(128, seed, noisy)
            app = run_alignment(128, seed, noisy, settle=settle)
            same &= bool(np.array_equal(whole[0].samples, app[0].samples))
            for way, r in (("undeferred", whole), ("app", app)):
                cpu[way].append(r[4] * 1e3)
                moves[way].append(r[8])
        st = np.asarray(settle) * 1e3
        for way in ("undeferred", "app"):
            c, m = np.concatenate(cpu[way]), np.concatenate(moves[way])
            several = m >= 2
            print(
                f"{'noisy' if noisy else 'noiseless':>9} {way:>10} {c.size:>4} "
                f"{np.median(c):7.2f} {np.percentile(c, 95):6.2f} {c.max():6.1f} "
                f"{int(several.sum()):>9} "
                f"{(c[several].max() if several.any() else float('nan')):9.1f} "
                + (
                    f"{np.median(st):10.2f} {st.max():10.1f} {str(same):>5}"
                    if way == "app" and st.size
                    else f"{'-':>10} {'-':>10} {str(same) if way == 'app' else '':>5}"
                )
            )


def section_exploration(seeds: list[int]) -> None:
    print(
        "\n## 2. Tries as weak evidence (d = 32; per round one 3-option query + one 20-item list,"
    )
    print(
        "##    the user tries one item of the list, Boltzmann β = 20); alignment after 30 / 100 rounds"
    )
    print(f"{'weight':>7} {'@30':>7} {'@100':>7}")
    for weight in (0.0, 0.1, 0.3, 1.0):
        a30, a100 = [], []
        for seed in seeds:
            rng = np.random.default_rng(seed)
            feats = unit_rows(rng, 2000, 32)
            w_true = unit_rows(rng, 1, 32)[0]
            model = LinearBayesReward(32, rng=np.random.default_rng(seed + 1), beta=BETA)
            for q in range(100):
                idx = rng.choice(2000, 3, replace=False)
                c = answer(feats[idx] @ w_true, rng, noisy=True)
                evs: list = [ChoiceEvidence(feats[idx], None if c == 3 else c)]
                shown = rng.choice(2000, 20, replace=False)
                r = BETA * (feats[shown] @ w_true)
                p = np.exp(r - r.max())
                t = int(rng.choice(20, p=p / p.sum()))
                if weight > 0:
                    evs.append(
                        ExplorationEvidence(
                            feats[shown[t]], feats[np.delete(shown, t)], weight=weight
                        )
                    )
                model.update(evs)
                if q == 29:
                    a30.append(model.alignment(w_true))
            a100.append(model.alignment(w_true))
        print(f"{weight:7.1f} {np.median(a30):7.3f} {np.median(a100):7.3f}")


def section_queries(n_items: int, repeats: int) -> None:
    print(f"\n## 3. Query selection on a {n_items:,}-item library (pool 500, 3 options + none)")
    print(f"{'d':>4} {'med ms':>7} {'p95 ms':>7} {'cpu med':>7} {'IG ours':>8} {'IG random':>9}")
    for d in (8, 32, 128):
        rng = np.random.default_rng(d)
        feats = unit_rows(rng, n_items, d)
        w_true = unit_rows(rng, 1, d)[0]
        model = LinearBayesReward(d, rng=np.random.default_rng(1), beta=BETA)
        for _ in range(20):
            idx = rng.choice(n_items, 3, replace=False)
            c = answer(feats[idx] @ w_true, rng, noisy=False)
            model.update(ChoiceEvidence(feats[idx], None if c == 3 else c))
        times, cpu, igs = [], [], []
        u = model.reward_samples(feats, n=256)
        for i in range(repeats):
            t, c0 = time.perf_counter(), time.process_time()
            q = select_query(model, feats, rng=np.random.default_rng(i))
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c0)
            igs.append(information_gain(u.T[q].T[None])[0])
        rand = np.stack([rng.choice(n_items, 3, replace=False) for _ in range(500)])
        ig_rand = information_gain(u.T[rand].transpose(0, 2, 1)).mean()
        t = np.array(times) * 1e3
        print(
            f"{d:>4} {np.median(t):7.1f} {np.percentile(t, 95):7.1f} {np.median(cpu) * 1e3:7.1f} "
            f"{np.median(igs):8.3f} {ig_rand:9.3f}"
        )


def section_suggest(n_items: int, n_events: int) -> None:
    from kuri_customizer.learning.preference.suggest import Suggester
    from kuri_customizer.names import BehaviorRef, Modality, Signal
    from kuri_customizer.store import Store

    print(
        f"\n## 4. Suggestion refresh: log an answer (SQLite) → sync → top-5 over {n_items:,} items"
    )
    print(
        f"{'d':>4} {'p50 ms':>7} {'p95 ms':>7} {'max ms':>7} {'cpu p50':>7} {'cpu p95':>7}"
        f" {'+query p50':>10} {'+query p95':>10} {'cpu p95':>7}"
    )
    for d in (32, 128):
        rng = np.random.default_rng(d)
        feats = rng.standard_normal((n_items, d)).astype(np.float32)
        refs = [BehaviorRef.builtin("visual", i) for i in range(n_items)]
        w_true = rng.standard_normal(d)
        with tempfile.TemporaryDirectory() as tmp:
            store = Store.open(Path(tmp))
            store.user("bench")

            def provide(
                m: Modality, s: Signal, r: list[BehaviorRef] = refs, f: np.ndarray = feats
            ) -> tuple[list[BehaviorRef], np.ndarray]:
                return r, f

            sug = Suggester(store, provide, user="bench", seed=0)
            sug.suggest("idle", "visual")
            times, cpu, tq, cq = refresh_times(sug, store, feats, w_true, rng, n_events, "visual")
            store.close()
        print_refresh(f"{d:>4}", times, cpu, tq, cq)


def refresh_times(sug, store, feats, w_true, rng, n_events, modality):
    """Per answer: (log → sync → top 5) and (that + the next query) wall / CPU seconds."""
    times, cpu, tq, cq = [], [], [], []
    opts = sug.next_query("idle", modality)
    for _ in range(n_events):
        r = np.array([feats[sug._synced("idle", modality).index[o]] @ w_true for o in opts])
        c = answer(r / np.sqrt(len(w_true)), rng, noisy=False)
        t, c0 = time.perf_counter(), time.process_time()
        store.log_query_answer("bench", "idle", modality, opts, None if c == 3 else opts[c])
        sug.suggest("idle", modality, top=5)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c0)
        opts = sug.next_query("idle", modality)
        tq.append(time.perf_counter() - t)
        cq.append(time.process_time() - c0)
    return times, cpu, tq, cq


def print_refresh(label: str, times, cpu, tq, cq) -> None:
    t, c = np.array(times) * 1e3, np.array(cpu) * 1e3
    q, qc = np.array(tq) * 1e3, np.array(cq) * 1e3
    print(
        f"{label} {np.median(t):7.1f} {np.percentile(t, 95):7.1f} {t.max():7.1f} "
        f"{np.median(c):7.1f} {np.percentile(c, 95):7.1f} {np.median(q):10.1f} "
        f"{np.percentile(q, 95):10.1f} {np.percentile(qc, 95):7.1f}"
    )


def _library_home(arg: Path | None) -> Path:
    from kuri_customizer.library import open_library

    root = arg or Path(tempfile.mkdtemp(prefix="kuri-bench-lib-"))
    open_library(root, build=True, progress=False).close()
    return root


def section_first_suggestion(library_home: Path | None, repeats: int) -> None:
    import os
    import resource
    import subprocess

    from kuri_customizer.library import clone_data_dir
    from kuri_customizer.store import Store

    home = _library_home(library_home)
    print("\n## 5. First suggestion on a fresh install (new process; library built, no models)")
    print(f"{'modality':>9} {'wall s (median)':>15} {'max':>6} {'cpu s':>6}")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    for mod in ("kinetic", "auditory", "visual", None):
        walls, cpus = [], []
        for k in range(repeats):
            with tempfile.TemporaryDirectory() as tmp:
                root = clone_data_dir(home, Path(tmp) / "home")
                with Store.open(root) as store:
                    store.user("new")
                cmd = [sys.executable, "-m", "kuri_customizer", "suggest", "--user", "new",
                       "--signal", ("idle", "searching", "has_item")[k % 3], "--data-dir", str(root)]  # fmt: skip
                if mod:
                    cmd += ["-m", mod]
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                t = time.perf_counter()
                subprocess.run(cmd, check=True, env=env, capture_output=True)
                walls.append(time.perf_counter() - t)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        print(
            f"{mod or 'all three':>9} {np.median(walls):15.2f} {max(walls):6.2f} {np.median(cpus):6.2f}"
        )


def section_real_refresh(library_home: Path | None, n_events: int) -> None:
    from kuri_customizer.learning.preference.suggest import default_suggester
    from kuri_customizer.library import clone_data_dir, open_library
    from kuri_customizer.store import Store

    home = _library_home(library_home)
    print(
        "\n## 6. Refresh on the real library (app features: kinetic [tags | text], others [content | tags]; prior)"
    )
    print(
        f"{'modality':>9} {'p50 ms':>7} {'p95 ms':>7} {'max ms':>7} {'cpu p50':>7} {'cpu p95':>7}"
        f" {'+query p50':>10} {'+query p95':>10} {'cpu p95':>7}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        root = clone_data_dir(home, Path(tmp) / "home")
        lib = open_library(root, build=False)
        store = Store.open(root)
        store.user("bench")
        for mod in ("kinetic", "auditory", "visual"):
            sug = default_suggester(store, root, lib, user="bench")
            sug.suggest("idle", mod)
            feats = sug._synced("idle", mod).feats
            rng = np.random.default_rng(len(mod))
            w_true = rng.standard_normal(feats.shape[1])
            print_refresh(
                f"{mod:>9}", *refresh_times(sug, store, feats, w_true, rng, n_events, mod)
            )
        store.close()
        lib.close()


def section_search_order(library_home: Path | None, n_answers: int) -> None:
    from kuri_customizer.app.services import Services
    from kuri_customizer.library import clone_data_dir, open_library
    from kuri_customizer.names import Modality, Signal
    from kuri_customizer.store import Store

    home = _library_home(library_home)
    cases = [("hollow", "beep"), ("metallic", "chime"), ("buzzy", "whistle"), ("pure", "chirp")]
    print(f"\n## 7. Search order after {n_answers} answers (auditory; top 10 of the search)")
    print("| prefers timbre | searches | tiebreak: timbre / kind | blend: timbre / kind |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        root = clone_data_dir(home, Path(tmp) / "home")
        lib = open_library(root, build=False)
        store = Store.open(root)
        services = Services(root, library=lib, store=store)
        for timbre, kind in cases:
            user = f"likes-{timbre}"
            store.user(user)
            sug = services._suggester(user)
            assert sug is not None
            for _ in range(n_answers):
                opts = sug.next_query(Signal.IDLE, Modality.AUDITORY)
                recs = lib.get_many(opts)
                liked = [b.ref for b in recs if b.recipe.get("timbre") == timbre]
                store.log_query_answer(user, "idle", "auditory", opts, liked[0] if liked else None)
            services._warmed.add((user, Signal.IDLE, Modality.AUDITORY))
            found = services.search(Modality.AUDITORY, kind)
            row = [timbre, kind]
            for mode in ("tiebreak", "blend"):
                top = services.rerank(user, Signal.IDLE, found, query=kind, mode=mode)[:10]
                pref = np.mean([b.recipe.get("timbre") == timbre for b in top])
                rel = np.mean([kind in b.tags or kind in b.name.lower() for b in top])
                row.append(f"{pref:.1f} / {rel:.1f}")
            print("| " + " | ".join(row) + " |")
        services.close()
        store.close()
        lib.close()


class _TemperTo(LinearBayesReward):
    """The shipped posterior, but each tempering step goes as far as ESS = ``frac``·N (the
    resampling threshold stays ``ess_threshold``): fewer tempered rounds, more degenerate
    resampling."""

    frac = 0.2

    def _next_temper(self, ll_new: np.ndarray, current: float) -> float:
        saved, self.ess_threshold = self.ess_threshold, self.frac
        try:
            return super()._next_temper(ll_new, current)
        finally:
            self.ess_threshold = saved


def section_schedules(seeds: list[int], gold_cfg: dict[str, int]) -> None:
    print("\n## 8. Cheaper SMC schedules at d = 128 (100 answers; ours / gold at the end)")
    print(f"{'user':>9} {'seed':>4} {'schedule':>22} {'ours/gold':>9} {'cpu mean':>8} "
          f"{'cpu max':>7} {'2+ moves':>8}")  # fmt: skip
    schedules: list[tuple[str, type[LinearBayesReward], dict]] = [
        ("shipped (ESS .5)", LinearBayesReward, {}),
        ("resample at ESS .3", LinearBayesReward, {"ess_threshold": 0.3}),
        ("temper to ESS .2", _TemperTo, {}),
    ]
    ratios: dict[str, list[float]] = {}
    for noisy in (False, True):
        for seed in seeds:
            gold = float("nan")
            for name, cls, kw in schedules:
                rng = np.random.default_rng(seed)
                feats = unit_rows(rng, 2000, 128)
                w_true = unit_rows(rng, 1, 128)[0]
                model = cls(128, rng=np.random.default_rng(seed + 1000), beta=BETA, **kw)
                table = FactorTable(128)
                cpu, moves = [], []
                for _ in range(100):
                    idx = rng.choice(2000, 3, replace=False)
                    c = answer(feats[idx] @ w_true, rng, noisy)
                    ev = ChoiceEvidence(feats[idx], None if c == 3 else c)
                    table.extend(factors_of(ev))
                    before, c0 = model.n_resamples, time.process_time()
                    model.update(ev)
                    cpu.append((time.process_time() - c0) * 1e3)
                    moves.append(model.n_resamples - before)
                if np.isnan(gold):
                    gold = gold_standard_alignment(
                        table, w_true, beta=BETA, rng=np.random.default_rng(seed + 3000), **gold_cfg
                    ).alignment
                ratio = model.alignment(w_true) / gold
                ratios.setdefault(name, []).append(ratio)
                print(f"{'noisy' if noisy else 'noiseless':>9} {seed:>4} {name:>22} {ratio:9.3f} "
                      f"{np.mean(cpu):8.2f} {np.max(cpu):7.1f} {sum(m >= 2 for m in moves):>8}")  # fmt: skip
    for name, r in ratios.items():
        print(
            f"  {name}: ours/gold mean {np.mean(r):.3f} (min {np.min(r):.3f}, max {np.max(r):.3f})"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one seed, smaller gold standard")
    ap.add_argument("--sections", default="1234567", help="which sections to run, e.g. 13")
    ap.add_argument("--seeds", type=int, default=None, help="number of seeds (quick 1, full 3)")
    ap.add_argument("--gold-chains", type=int, default=None, help="gold-standard chains")
    ap.add_argument("--gold-steps", type=int, default=None, help="gold-standard recorded moves")
    ap.add_argument("--library-home", type=Path, default=None, help="a built library (5–7)")
    args = ap.parse_args()
    seeds = list(range(args.seeds if args.seeds else (1 if args.quick else 3)))
    gold = (
        {"n_chains": 1000, "burn_in": 200, "n_steps": 400}
        if args.quick
        else {"n_chains": 2000, "burn_in": 300, "n_steps": 1000}
    )
    if args.gold_chains:
        gold["n_chains"] = args.gold_chains
    if args.gold_steps:
        gold["n_steps"] = args.gold_steps
    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else "?"
    print(
        f"# bench_preference ({'quick' if args.quick else 'full'}), seeds {seeds}, load average {load}"
    )
    print("# wall-clock times suffer on a busy machine; 'cpu' columns are this process's CPU time")
    t0 = time.time()
    with single_blas_thread():
        if "1" in args.sections:
            section_alignment(seeds, gold)
        if "2" in args.sections:
            section_exploration(seeds)
        if "3" in args.sections:
            section_queries(6000, 10 if args.quick else 30)
        if "4" in args.sections:
            section_suggest(6000, 20 if args.quick else 40)
        if "5" in args.sections:
            section_first_suggestion(args.library_home, 1 if args.quick else 3)
        if "6" in args.sections:
            section_real_refresh(args.library_home, 20 if args.quick else 40)
        if "7" in args.sections:
            section_search_order(args.library_home, 10)
        if "8" in args.sections:
            section_schedules(seeds, gold)
    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else "?"
    print(f"\ntotal {time.time() - t0:.0f} s; load average at the end {load}")


if __name__ == "__main__":
    main()
