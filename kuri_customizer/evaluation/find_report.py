"""Tables, paired tests and a plot of find-rank results (:mod:`kuri_customizer.evaluation.find`).

Files in the output folder::

    find_rows.csv       one row per method × case × k × draw (rank, basis, shown…)
    find_summary.csv    population, modality, method, k, subset, n, median, q1, q3, top10, top100
    find_tests.csv      paired Wilcoxon signed-rank tests across people
    find_training.csv   every trained model (method, fold, CPU s, validation)
    find_settings.json  the settings, notes and CPU / wall time
    find_report.md      the tables
    find_<population>_<modality>.png   median find-rank against k per method

A case's rank at k is the mean over its draws (top-10 / top-100 shares likewise). Subsets:
``all`` cases, ``shown`` (f was in one of the person's recorded lists) and ``never shown``;
for study 2's rankers (population ``ranking``, k = training pairs) ``shown`` means the
favorite's condition is not ``random``, and a table splits the ranks by condition.
Paired tests: per person the mean of their cases' ranks, method A vs method B over the people
both have (two-sided Wilcoxon signed-rank, zero differences dropped).
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer import paths
from kuri_customizer.evaluation.find import FRESH, FindResult

SUBSETS = ("all", "shown", "never shown")


def _csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (json.dumps(v) if isinstance(v, (dict, list)) else v) for k, v in r.items()})
    paths.atomic_write_text(path, buf.getvalue())


def case_ranks(
    rows: Sequence[dict[str, Any]],
) -> dict[tuple[str, str], dict[tuple[str, str], dict[str, Any]]]:
    """(method, k) → (user, signal) → {rank: mean over draws, top10, top100, shown}."""
    acc: dict[tuple[str, str], dict[tuple[str, str], list[dict[str, Any]]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for r in rows:
        acc[(r["method"], str(r["k"]))][(r["user"], r["signal"])].append(r)
    out: dict[tuple[str, str], dict[tuple[str, str], dict[str, Any]]] = {}
    for key, per in acc.items():
        out[key] = {}
        for case, rs in per.items():
            ranks = np.array([float(r["rank"]) for r in rs])
            out[key][case] = {
                "rank": float(ranks.mean()),
                "top10": float(np.mean(ranks <= 10)),
                "top100": float(np.mean(ranks <= 100)),
                "shown": bool(rs[0]["shown"]),
                "basis": rs[0]["basis"],
            }
    return out


def _k_order(k: str) -> tuple[int, str]:
    return (10**6, k) if not k.isdigit() else (int(k), "")


def summarize(res: FindResult) -> list[dict[str, Any]]:
    """One row per method × k × subset."""
    out = []
    cr = case_ranks(res.rows)
    methods = list(dict.fromkeys(r["method"] for r in res.rows))
    for (method, k), per in sorted(
        cr.items(), key=lambda kv: (methods.index(kv[0][0]), _k_order(kv[0][1]))
    ):
        for subset in SUBSETS:
            vals = [
                v for v in per.values()
                if subset == "all" or (v["shown"] if subset == "shown" else not v["shown"])
            ]  # fmt: skip
            if not vals:
                continue
            ranks = np.array([v["rank"] for v in vals])
            out.append({
                "population": res.population, "modality": res.modality.value, "method": method,
                "k": k, "subset": subset, "n": len(vals), "median": float(np.median(ranks)),
                "q1": float(np.percentile(ranks, 25)), "q3": float(np.percentile(ranks, 75)),
                "top10": float(np.mean([v["top10"] for v in vals])),
                "top100": float(np.mean([v["top100"] for v in vals])),
                "n_items": int(res.rows[0]["n_items"]),
            })  # fmt: skip
    return out


def per_person(res: FindResult, method: str, k: str) -> dict[str, float]:
    """user → mean find-rank of their cases at k."""
    cr = case_ranks(res.rows).get((method, k), {})
    acc: dict[str, list[float]] = defaultdict(list)
    for (user, _), v in cr.items():
        acc[user].append(v["rank"])
    return {u: float(np.mean(v)) for u, v in acc.items()}


def paired_test(res: FindResult, a: str, b: str, k: str) -> dict[str, Any] | None:
    """Wilcoxon signed-rank of per-person mean ranks, ``a`` vs ``b`` at ``k`` (None if < 5 people)."""
    from scipy.stats import wilcoxon

    pa, pb = per_person(res, a, k), per_person(res, b, k)
    users = sorted(set(pa) & set(pb))
    if len(users) < 5:
        return None
    x = np.array([pa[u] for u in users])
    y = np.array([pb[u] for u in users])
    d = x - y
    if not np.any(d != 0):
        p = 1.0
    else:
        p = float(wilcoxon(x, y, zero_method="wilcox", alternative="two-sided").pvalue)
    return {
        "population": res.population, "modality": res.modality.value, "k": k, "a": a, "b": b,
        "n_people": len(users), "median_a": float(np.median(x)), "median_b": float(np.median(y)),
        "a_better": int(np.sum(d < 0)), "b_better": int(np.sum(d > 0)), "p": p,
    }  # fmt: skip


def best_method(res: FindResult, k: str = "0", *, exclude: Sequence[str] = ("oracle",)) -> str:
    """The method with the lowest median find-rank over all cases at ``k``."""
    rows = [r for r in summarize(res) if r["k"] == k and r["subset"] == "all"
            and r["method"] not in exclude]  # fmt: skip
    return min(rows, key=lambda r: (r["median"], -r["top100"]))["method"]


def tests(
    res: FindResult, refs: Sequence[str] = ("tags", "text", "default", "id", "random")
) -> list[dict[str, Any]]:
    """The best method at k = 0 against each reference, every other feature method (a
    candidate for a default) against ``default``, ``tags`` and ``text``, and both defaults
    against the orderings, at every k."""
    methods = set(r["method"] for r in res.rows)
    order = list(dict.fromkeys(r["method"] for r in res.rows))
    best = best_method(res)
    ks = sorted({str(r["k"]) for r in res.rows}, key=_k_order)
    others = [m for m in order if m not in {best, *refs, *FRESH, "oracle"}]
    out = []
    for k in ks:
        for a, ref in [(best, r) for r in refs] + [
            (m, r) for m in others for r in ("default", "tags", "text")
        ]:
            if ref in methods and ref != a:
                t = paired_test(res, a, ref, k)
                if t:
                    out.append(t)
        for base in ("default", *FRESH):  # the defaults vs the orderings with no model
            if base not in methods:
                continue
            also = {"default": ("tags", "text"), "fresh+text": ("fresh",)}.get(base, ())
            for ref in ("id", "random", *also):
                if ref in methods:
                    t = paired_test(res, base, ref, k)
                    if t and t not in out:
                        out.append(t)
    return out


def condition_table(res: FindResult) -> list[str]:
    """Study 2 (population ``ranking``): the favorite's median find-rank per condition (the
    feature method whose neighbour the favorite was), per method, at every pair count."""
    conds = sorted({str(r.get("condition", "unknown")) for r in res.rows})
    ks = sorted({str(r["k"]) for r in res.rows}, key=_k_order)
    methods = list(dict.fromkeys(r["method"] for r in res.rows))
    count = {c: len({r["user"] for r in res.rows if r.get("condition") == c}) for c in conds}
    lines = ["### By the favorite's condition: median find-rank at n pairs (0 / 10 / 30 / 70)", "",
             "| method | " + " | ".join(f"{c} (n {count[c]})" for c in conds) + " |",
             "|---|" + "---|" * len(conds)]  # fmt: skip
    for m in methods:
        cells = []
        for c in conds:
            meds = []
            for k in ks:
                v = [float(r["rank"]) for r in res.rows if r["method"] == m
                     and str(r["k"]) == k and r.get("condition") == c]  # fmt: skip
                meds.append(f"{np.median(v):.0f}" if v else "–")
            cells.append(" / ".join(meds))
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return lines + [""]


def markdown(results: Sequence[FindResult], *, command: str = "") -> str:
    """The report: per (population, modality) a table of methods × k."""
    lines = ["# Find-rank", ""]
    if command:
        lines += ["```", command, "```", ""]
    for res in results:
        summ = summarize(res)
        n_items = summ[0]["n_items"] if summ else 0
        lines += [
            f"## {res.population} / {res.modality.value} ({n_items} items)", "",
            f"CPU {res.cpu_seconds / 60:.1f} min, wall {res.seconds / 60:.1f} min.", "",
        ]  # fmt: skip
        lines += [f"- {n}" for n in res.notes] + [""]
        ks = sorted({r["k"] for r in summ}, key=_k_order)
        methods = list(dict.fromkeys(r["method"] for r in summ))
        for subset in SUBSETS:
            cell = {(r["method"], r["k"]): r for r in summ if r["subset"] == subset}
            if not cell:
                continue
            lines += [f"### {subset} cases: median find-rank [q1–q3] · top 10 · top 100", ""]
            ns = {
                k: max((cell[(m, k)]["n"] for m in methods if (m, k) in cell), default=0)
                for k in ks
            }
            lines.append("| method | " + " | ".join(f"k = {k} (n {ns[k]})" for k in ks) + " |")
            lines.append("|---|" + "---|" * len(ks))
            for m in methods:
                cells = []
                for k in ks:
                    r = cell.get((m, k))
                    cells.append(
                        "" if r is None
                        else f"{r['median']:.0f} [{r['q1']:.0f}–{r['q3']:.0f}] · {r['top10']:.2f} · {r['top100']:.2f}"
                    )  # fmt: skip
                lines.append(f"| {m} | " + " | ".join(cells) + " |")
            lines.append("")
        if res.population == "ranking":
            lines += condition_table(res)
        ts = tests(res)
        if ts:
            lines += ["### Paired tests (Wilcoxon signed-rank over people, per-person mean rank)", "",
                      "| k | A | B | people | median A | median B | A better | B better | p |",
                      "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
            for t in ts:
                lines.append(
                    f"| {t['k']} | {t['a']} | {t['b']} | {t['n_people']} | {t['median_a']:.0f} | "
                    f"{t['median_b']:.0f} | {t['a_better']} | {t['b_better']} | {t['p']:.3g} |"
                )
            lines.append("")
        if res.training:
            cpu: dict[str, float] = defaultdict(float)
            for t in res.training:
                cpu[t["method"]] += float(t.get("cpu_seconds", 0.0))
            lines += [
                "Training CPU s (all folds): " + ", ".join(f"{m} {v:.0f}" for m, v in cpu.items()),
                "",
            ]
    return "\n".join(lines) + "\n"


def _plot(res: FindResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summ = [r for r in summarize(res) if r["subset"] == "all" and r["k"].isdigit()]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for m in dict.fromkeys(r["method"] for r in summ):
        pts = sorted((int(r["k"]), r["median"]) for r in summ if r["method"] == m)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=m)
    ax.set_yscale("log")
    ax.set_xlabel("pieces of evidence k")
    ax.set_ylabel("median find-rank (log)")
    ax.set_title(f"find-rank: {res.population} / {res.modality.value}")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    paths.atomic_write_bytes(path, buf.getvalue())


def write_find_report(results: Sequence[FindResult], out: Path, *, command: str = "") -> list[Path]:
    """Write every file (see the module docstring); returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [r for res in results for r in res.rows]
    files = [out / n for n in ("find_rows.csv", "find_summary.csv", "find_tests.csv",
                               "find_training.csv", "find_settings.json", "find_report.md")]  # fmt: skip
    _csv(files[0], rows, ["population", "modality", "method", "user", "signal", "k", "draw",
                          "rank", "n_items", "shown", "basis", "n_pool", "fold", "condition"])  # fmt: skip
    summ = [r for res in results for r in summarize(res)]
    _csv(files[1], summ, ["population", "modality", "method", "k", "subset", "n", "median", "q1",
                          "q3", "top10", "top100", "n_items"])  # fmt: skip
    _csv(files[2], [t for res in results for t in tests(res)],
         ["population", "modality", "k", "a", "b", "n_people", "median_a", "median_b",
          "a_better", "b_better", "p"])  # fmt: skip
    train = [{"population": res.population, "modality": res.modality.value, **t}
             for res in results for t in res.training]  # fmt: skip
    cols = list(dict.fromkeys(k for t in train for k in t)) or ["method"]
    _csv(files[3], train, cols)
    settings = {
        "settings": results[0].settings.to_json() if results else {},
        "parts": [{"population": r.population, "modality": r.modality.value, "notes": r.notes,
                   "cpu_seconds": round(r.cpu_seconds, 1), "wall_seconds": round(r.seconds, 1)}
                  for r in results],
        "command": command,
    }  # fmt: skip
    paths.atomic_write_text(files[4], json.dumps(settings, indent=2, default=str) + "\n")
    paths.atomic_write_text(files[5], markdown(results, command=command))
    for res in results:
        p = out / f"find_{res.population}_{res.modality.value}.png"
        _plot(res, p)
        files.append(p)
    return files
