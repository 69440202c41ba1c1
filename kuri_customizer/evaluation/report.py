"""Write an evaluation's results: CSVs of every number, Markdown tables, PNG plots, a summary.

Files in the output folder::

    results.csv     population, modality, method, dim, pid, signal, metric, value
    summary.csv     population, modality, method, dim, metric, mean, sem, n
    curves.csv      population, modality, method, dim, variant, query, alignment, sem
    noise.csv       population, modality, method, eps, pid, final_alignment
    weighting.csv   population, modality, method, dim, pid, auc_unweighted, auc_weighted
    training.csv    population, modality, method, dim, epochs_run, ..., config
    tests.csv       paired t-tests (Bonferroni) behind the summary
    settings.json   every setting, the skipped parts and the run time
    report.md       the tables (methods × dims per modality) and the summary
    eval_<population>_<modality>_{completeness,alignment,noise}.png
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer import paths
from kuri_customizer.evaluation.metrics import paired_tests
from kuri_customizer.evaluation.runner import EvalResults, ModalityResult

METRIC_LABELS = {
    "auc": "AUC of alignment (paper: mean over posterior of cos)",
    "auc_mean": "AUC of alignment (authors' code: cos of posterior mean)",
    "tpa_test": "held-out preference accuracy (30 test pairs)",
    "tpa_train": "training-pair accuracy (70 pairs; what the paper published as TPA)",
    "explainability": "explainability: max cos(favorite, designers' exemplars)",
    "explainability_centered": "explainability, centered features (extra): max cos after subtracting the library mean",
    "final_alignment": "alignment after the last query",
}


def _csv(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (json.dumps(v) if isinstance(v, (dict, list)) else v) for k, v in r.items()})
    paths.atomic_write_text(path, buf.getvalue())


def _by(part: ModalityResult) -> dict[tuple[str, int, str], dict[str, float]]:
    """(method, dim, metric) → pid → value."""
    out: dict[tuple[str, int, str], dict[str, float]] = defaultdict(dict)
    for r in part.rows:
        out[(r["method"], r["dim"], r["metric"])][r["pid"]] = r["value"]
    return out


def _stat(values: list[float]) -> tuple[float, float, int]:
    a = np.asarray(values, dtype=np.float64)
    if len(a) == 0:
        return float("nan"), float("nan"), 0
    sem = float(a.std(ddof=1) / np.sqrt(len(a))) if len(a) > 1 else 0.0
    return float(a.mean()), sem, len(a)


def _methods(part: ModalityResult) -> list[str]:
    return list(dict.fromkeys(r["method"] for r in part.rows))


def _dims(part: ModalityResult) -> list[int]:
    return sorted({r["dim"] for r in part.rows})


def _table(part: ModalityResult, metric: str, by: dict) -> str:
    dims = [d for d in _dims(part) if any((m, d, metric) in by for m in _methods(part))]
    if not dims:
        return ""
    lines = [
        "| method | " + " | ".join(f"d={d}" for d in dims) + " |",
        "|---" * (len(dims) + 1) + "|",
    ]
    for m in _methods(part):
        cells = []
        for d in dims:
            mean, sem, n = _stat(list(by.get((m, d, metric), {}).values()))
            cells.append("" if n == 0 else f"{mean:.3f} ± {sem:.3f}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _tests(part: ModalityResult, by: dict, metric: str, dim: int) -> tuple[str | None, list[Any]]:
    """Best method by mean, and its paired tests against every other (Bonferroni)."""
    scores = {}
    for m in _methods(part):
        vals = by.get((m, dim, metric))
        if vals:
            scores[m] = vals
    if len(scores) < 2:
        return None, []
    common = sorted(set.intersection(*(set(v) for v in scores.values())))
    arrays = {m: [v[p] for p in common] for m, v in scores.items()}
    best = max(arrays, key=lambda m: float(np.mean(arrays[m])))
    tests = paired_tests(arrays, against=best)
    return best, tests


def _plots(part: ModalityResult, by: dict, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stem = f"eval_{part.population}_{part.modality.value}"
    names = []
    methods = _methods(part)
    # completeness bars
    fig, ax = plt.subplots(figsize=(7, 3.5))
    x = np.arange(len(methods))
    for k, (metric, label) in enumerate(
        (("tpa_test", "held-out (30 pairs)"), ("tpa_train", "training pairs (paper's TPA)"))
    ):
        stats = [
            _stat(list(by.get((m, part.completeness_dim, metric), {}).values())) for m in methods
        ]
        ax.bar(
            x + (k - 0.5) * 0.38,
            [s[0] for s in stats],
            0.38,
            yerr=[s[1] for s in stats],
            capsize=3,
            label=label,
        )
    ax.axhline(0.5, color="grey", lw=0.8, ls="--")
    ax.set_xticks(x, methods, rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("preference accuracy")
    ax.set_title(
        f"Completeness, {part.population} {part.modality.value}, d={part.completeness_dim} (mean ± sem)"
    )
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / f"{stem}_completeness.png", dpi=110)
    plt.close(fig)
    names.append(f"{stem}_completeness.png")
    # alignment curves at the smallest d
    dmin = min(_dims(part))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for m in methods:
        pts = sorted((c["query"], c["alignment"], c["sem"]) for c in part.curves
                     if c["method"] == m and c["dim"] == dmin and c["variant"] == "paper")  # fmt: skip
        if pts:
            q, a, e = map(np.array, zip(*pts, strict=True))
            ax.plot(q, a, label=m)
            ax.fill_between(q, a - e, a + e, alpha=0.15)
    ax.set_xlabel("queries")
    ax.set_ylabel("alignment (mean posterior cos)")
    ax.set_title(f"Alignment curves, {part.population} {part.modality.value}, d={dmin}")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(out / f"{stem}_alignment.png", dpi=110)
    plt.close(fig)
    names.append(f"{stem}_alignment.png")
    if part.noise:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for m in methods:
            by_eps: dict[float, list[float]] = defaultdict(list)
            for r in part.noise:
                if r["method"] == m:
                    by_eps[r["eps"]].append(r["final_alignment"])
            if by_eps:
                eps = sorted(by_eps)
                st = [_stat(by_eps[e]) for e in eps]
                ax.errorbar(
                    eps, [s[0] for s in st], yerr=[s[1] for s in st], marker="o", capsize=2, label=m
                )
        ax.set_xlabel("feature noise ε")
        ax.set_ylabel("final alignment")
        ax.set_title(f"Noise robustness, {part.population} {part.modality.value}")
        ax.legend(fontsize=7, ncol=3)
        fig.tight_layout()
        fig.savefig(out / f"{stem}_noise.png", dpi=110)
        plt.close(fig)
        names.append(f"{stem}_noise.png")
    return names


def write_report(results: EvalResults, out: Path, *, command: str = "") -> dict[str, Path]:
    """Write every output file into ``out`` (created); returns name → path."""
    from scipy import stats as sstats

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows, curves, noise, weighting, training, summary, tests_rows = [], [], [], [], [], [], []
    head = ["# Evaluation results", ""]
    if command:
        head += ["Reproduce with:", "", f"    {command}", ""]
    head += [f"Run time: {results.seconds / 60:.1f} min. Settings: `settings.json`.", ""]
    if results.skipped:
        head += ["## Skipped", ""] + [f"- {s}" for s in results.skipped] + [""]
    md: list[str] = []
    md_summary = ["## Summary", ""]
    for part in results.parts:
        key = {"population": part.population, "modality": part.modality.value}
        rows += [{**key, **r} for r in part.rows]
        curves += [{**key, **r} for r in part.curves]
        noise += [{**key, **r} for r in part.noise]
        weighting += [{**key, **r} for r in part.weighting]
        training += [{**key, **{k: v for k, v in r.items()}} for r in part.training]
        by = _by(part)
        for (m, d, metric), vals in sorted(
            by.items(), key=lambda kv: (kv[0][2], kv[0][0], kv[0][1])
        ):
            mean, sem, n = _stat(list(vals.values()))
            summary.append(
                {**key, "method": m, "dim": d, "metric": metric, "mean": mean, "sem": sem, "n": n}
            )
        title = f"{part.population} / {part.modality.value}"
        md += [f"## {title}", ""] + [f"- {n}" for n in part.notes] + [""]
        for metric in (
            "auc",
            "auc_mean",
            "tpa_test",
            "tpa_train",
            "explainability",
            "explainability_centered",
        ):
            t = _table(part, metric, by)
            if t:
                md += [f"### {METRIC_LABELS[metric]}", "", t, ""]
        if part.noise:
            eps = sorted({r["eps"] for r in part.noise})
            md += ["### Final alignment under feature noise Φ + ε·N(0,1)", "",
                   "| method | " + " | ".join(f"ε={e}" for e in eps) + " |", "|---" * (len(eps) + 1) + "|"]  # fmt: skip
            for m in _methods(part):
                cells = [
                    f"{_stat([r['final_alignment'] for r in part.noise if r['method'] == m and r['eps'] == e])[0]:.3f}"
                    for e in eps
                ]
                md.append(f"| {m} | " + " | ".join(cells) + " |")
            md.append("")
        if part.weighting:
            a0 = np.array([r["auc_unweighted"] for r in part.weighting])
            a1 = np.array([r["auc_weighted"] for r in part.weighting])
            wins = int(np.sum(a1 > a0))
            binom = sstats.binomtest(wins, len(a0), 0.5).pvalue if len(a0) else float("nan")
            tt = paired_tests({"weighted": a1, "unweighted": a0}, against="unweighted")[0]
            md += ["### Time-weighted training (clea, w(i) = i/N)", "",
                   f"AUC unweighted {a0.mean():.3f}, weighted {a1.mean():.3f}; weighted wins {wins}/{len(a0)} "
                   f"(binomial p = {binom:.3g}); paired t = {tt.t:.2f}, p = {tt.p:.3g}.", ""]  # fmt: skip
        for metric, dim, label in (("auc", min(_dims(part)), "simplicity/minimality (AUC)"),
                                   ("tpa_test", part.completeness_dim, "completeness (held-out)")):  # fmt: skip
            best, tests = _tests(part, by, metric, dim)
            if best is None:
                continue
            for t in tests:
                tests_rows.append({**key, "metric": metric, "dim": dim, **t.__dict__})
            worse = [f"{t.a} (p_bonf = {t.p_bonferroni:.3g})" for t in tests]
            md_summary.append(f"- **{title}**, {label} at d={dim}: best **{best}** "
                              f"({tests[0].mean_b:.3f}); vs " + ", ".join(worse))  # fmt: skip
        for img in _plots(part, by, out):
            md += [f"![{img}]({img})", ""]
    md = head + md_summary + [""] + md
    _csv(
        out / "results.csv",
        rows,
        ["population", "modality", "method", "dim", "pid", "signal", "metric", "value"],
    )
    _csv(
        out / "summary.csv",
        summary,
        ["population", "modality", "method", "dim", "metric", "mean", "sem", "n"],
    )
    _csv(
        out / "curves.csv",
        curves,
        ["population", "modality", "method", "dim", "variant", "query", "alignment", "sem"],
    )
    _csv(
        out / "noise.csv",
        noise,
        ["population", "modality", "method", "eps", "pid", "final_alignment"],
    )
    _csv(
        out / "weighting.csv",
        weighting,
        ["population", "modality", "method", "dim", "pid", "auc_unweighted", "auc_weighted"],
    )
    tcols = ["population", "modality", "method", "dim", "epochs_run", "best_epoch", "val_triplet_acc",
             "initial_val_triplet_acc", "train_seconds", "steps", "n_train_sets", "config"]  # fmt: skip
    _csv(out / "training.csv", training, tcols)
    _csv(
        out / "tests.csv",
        tests_rows,
        [
            "population",
            "modality",
            "metric",
            "dim",
            "a",
            "b",
            "mean_a",
            "mean_b",
            "t",
            "p",
            "p_bonferroni",
            "n",
        ],
    )
    meta = {
        "settings": results.settings.to_json(),
        "skipped": results.skipped,
        "seconds": results.seconds,
        "command": command,
    }
    paths.atomic_write_text(out / "settings.json", json.dumps(meta, indent=2, default=str))
    paths.atomic_write_text(out / "report.md", "\n".join(md) + "\n")
    paths.atomic_write_text(
        out / "results.json", json.dumps(results_to_json(results), default=float)
    )
    return {p.name: p for p in out.iterdir() if p.is_file()}


def results_to_json(results: EvalResults) -> dict[str, Any]:
    """Every number of a run as plain JSON (``--merge`` reads it back)."""
    return {
        "settings": results.settings.to_json(),
        "skipped": results.skipped,
        "seconds": results.seconds,
        "parts": [
            {
                "population": p.population, "modality": p.modality.value, "rows": p.rows, "curves": p.curves,
                "noise": p.noise, "training": p.training, "weighting": p.weighting, "notes": p.notes,
                "completeness_dim": p.completeness_dim,
            }
            for p in results.parts
        ],
    }  # fmt: skip


def merge_results(folders: list[Path]) -> EvalResults:
    """Join runs (e.g. method subsets run in parallel) into one; settings of the first, with the
    union of methods and dims. Participants and seeds must match across runs (same settings).

    Raises:
        KuriError: a folder without ``results.json``.
    """
    import dataclasses

    from kuri_customizer.errors import KuriError
    from kuri_customizer.evaluation.features import TrainSettings
    from kuri_customizer.evaluation.runner import EvalSettings
    from kuri_customizer.names import parse_modality

    loaded = []
    for f in folders:
        path = Path(f) / "results.json"
        if not path.is_file():
            raise KuriError(f"--merge {f}: no results.json (not an evaluate output folder)")
        loaded.append(json.loads(path.read_text()))
    s0 = dict(loaded[0]["settings"])
    s0["modalities"] = tuple(parse_modality(m) for m in s0["modalities"])
    s0["train"] = TrainSettings(**s0["train"])
    for k in ("populations", "methods", "dims", "noise_eps"):
        s0[k] = tuple(s0[k])
    methods = tuple(dict.fromkeys(m for d in loaded for m in d["settings"]["methods"]))
    dims = tuple(sorted({x for d in loaded for x in d["settings"]["dims"]}))
    settings = dataclasses.replace(EvalSettings(**s0), methods=methods, dims=dims)
    out = EvalResults(settings, seconds=sum(d["seconds"] for d in loaded))
    by_key: dict[tuple[str, str], ModalityResult] = {}
    for d in loaded:
        out.skipped += [s for s in d["skipped"] if s not in out.skipped]
        for p in d["parts"]:
            key = (p["population"], p["modality"])
            if key not in by_key:
                by_key[key] = ModalityResult(p["population"], parse_modality(p["modality"]),
                                             notes=list(p["notes"]), completeness_dim=p["completeness_dim"])  # fmt: skip
                out.parts.append(by_key[key])
            mr = by_key[key]
            for name in ("rows", "curves", "noise", "training", "weighting"):
                getattr(mr, name).extend(p[name])
            mr.notes += [n for n in p["notes"] if n not in mr.notes]
    return out
