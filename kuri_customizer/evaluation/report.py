"""Write an evaluation's results: CSVs of every number, Markdown tables, PNG plots, a summary.

Files in the output folder::

    results.csv     population, modality, protocol, method, dim, pid, signal, metric, value
    summary.csv     population, modality, protocol, method, dim, metric, mean, sem, n, flag
    curves.csv      population, modality, protocol, method, dim, variant, query, alignment, sem
    noise.csv       population, modality, protocol, method, eps, pid, final_alignment
    weighting.csv   population, modality, protocol, method, dim, pid, auc_unweighted, auc_weighted
    training.csv    population, modality, protocol, method, dim, epochs_run, ..., flag, config
    evidence.csv    population, modality, pid, favorite pairs removed from training, with_favorite
    tests.csv       paired t-tests (Bonferroni) behind the summary and after the ANOVA
    anova.csv       two-way repeated-measures ANOVA (algorithm × dimension) of the AUC
    settings.json   every setting, the skipped parts, wall and CPU time
    report.md       the tables (methods × dims per modality and protocol) and the summary
    eval_<population>_<modality>_{completeness,alignment,noise}.png
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer import paths
from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation.features import ALL_METHODS, TrainSettings
from kuri_customizer.evaluation.metrics import paired_tests, posthoc_tests, rm_anova
from kuri_customizer.evaluation.runner import EvalResults, EvalSettings, ModalityResult
from kuri_customizer.names import parse_modality

METRIC_LABELS = {
    "auc": "AUC of alignment (paper: mean over posterior of cos)",
    "auc_mean": "AUC of alignment (authors' code: cos of posterior mean)",
    "tpa_test": "held-out preference accuracy (30 test pairs)",
    "tpa_train": "training-pair accuracy (70 pairs; what the paper published as TPA)",
    "explainability": "explainability: max cos(favorite, designers' exemplars)",
    "explainability_centered": "explainability, centered features (extra): max cos after subtracting the library mean",
    "final_alignment": "alignment after the last query",
}
AUTHORS_LABELS = {
    **METRIC_LABELS,
    "auc": "AUC of alignment, authors' code: cos of posterior mean, q=0 set to 0, cut at its peak, "
    "trapz dx=.01 over the 70 replayed pairs (mean curve of 100 orderings)",
    "tpa_test": "held-out preference accuracy (30 test pairs; favorite kept in training)",
}


def _title(part: ModalityResult) -> str:
    return f"{part.population} / {part.modality.value} — {part.protocol} protocol"


def runtime_line(results: EvalResults) -> str:
    """The run's true wall time (a merge: first start to last end, never a sum) and CPU time."""
    cpu = f"; CPU time {results.cpu_seconds / 60:.1f} min" if results.cpu_seconds else ""
    if not results.merged_from:
        return f"Run time: {results.seconds / 60:.1f} min wall{cpu}."
    parts = ", ".join(f"{r['wall_seconds'] / 60:.1f}" for r in results.merged_from)
    if np.isnan(results.seconds):
        return (
            f"Run time: merged from {len(results.merged_from)} runs of {parts} min wall each; "
            f"their overall wall time is unknown (a run without start/end times){cpu}."
        )
    return (
        f"Run time: {results.seconds / 60:.1f} min wall, from the first run's start to the last "
        f"one's end ({len(results.merged_from)} runs merged, of {parts} min each){cpu}."
    )


def side_by_side(results: EvalResults, *, dim: int | None = None) -> str:
    """Markdown: AUC at d (default: the smallest) per method under every protocol run, with the
    paper's Table I value where it has one."""
    from kuri_customizer.evaluation.authors_code import PAPER_TABLE_I

    out = []
    groups: dict[tuple[str, str], list[ModalityResult]] = defaultdict(list)
    for part in results.parts:
        groups[(part.population, part.modality.value)].append(part)
    for (pop, mod), parts in groups.items():
        d = dim if dim is not None else min(_dims(parts[0]) or [8])
        cols: list[tuple[str, ModalityResult, str]] = []
        for part in parts:
            if part.protocol == "default":
                cols += [("default: AUC (mean posterior cos)", part, "auc"),
                         ("default: AUC (cos of mean)", part, "auc_mean")]  # fmt: skip
            else:
                cols.append(("authors-code: AUC (cut at peak)", part, "auc"))
        methods = list(dict.fromkeys(m for p in parts for m in _methods(p)))
        lines = [f"#### {pop} / {mod}: AUC of alignment at d={d}, protocols side by side", "",
                 "| method | " + " | ".join(c[0] for c in cols) + " | paper (Table I) |",
                 "|---" * (len(cols) + 2) + "|"]  # fmt: skip
        for m in methods:
            cells = []
            for _, part, metric in cols:
                mean, sem, n = _stat(list(_by(part).get((m, d, metric), {}).values()))
                flag = " ⚑" if (m, d) in part.flags() else ""
                cells.append("" if n == 0 else f"{mean:.3f} ± {sem:.3f}{flag}")
            paper = PAPER_TABLE_I.get((mod, m)) if d == 8 else None
            lines.append(f"| {m} | " + " | ".join(cells) + f" | {'' if paper is None else paper} |")
        if any(p.flags() for p in parts):
            lines += ["", "⚑ = flagged (not a trained encoder; see the flags of that section)."]
        out += lines + [""]
    return "\n".join(out)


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
    flags = part.flags()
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
            flag = " ⚑" if (m, d) in flags else ""
            cells.append("" if n == 0 else f"{mean:.3f} ± {sem:.3f}{flag}")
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

    stem = f"eval_{part.population}_{part.modality.value}" + (
        "" if part.protocol == "default" else f"_{part.protocol}"
    )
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
        variant = "paper" if part.protocol == "default" else part.protocol
        pts = sorted((c["query"], c["alignment"], c["sem"]) for c in part.curves
                     if c["method"] == m and c["dim"] == dmin and c["variant"] == variant)  # fmt: skip
        if pts:
            q, a, e = map(np.array, zip(*pts, strict=True))
            ax.plot(q, a, label=m)
            ax.fill_between(q, a - e, a + e, alpha=0.15)
    ax.set_xlabel("queries")
    ax.set_ylabel(
        "alignment (mean posterior cos)" if part.protocol == "default" else "cos of posterior mean"
    )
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
    rows, curves, noise, weighting, training, summary = [], [], [], [], [], []
    tests_rows: list[dict[str, Any]] = []
    anova_rows: list[dict[str, Any]] = []
    evidence: list[dict[str, Any]] = []
    head = ["# Evaluation results", ""]
    if command:
        head += ["Reproduce with:", "", f"    {command}", ""]
    head += [runtime_line(results) + " Settings: `settings.json`.", ""]
    if results.skipped:
        head += ["## Skipped", ""] + [f"- {s}" for s in results.skipped] + [""]
    all_flags = [
        f"- **{_title(p)}**, {m} d={d}: {why}"
        for p in results.parts
        for (m, d), why in sorted(p.flags().items())
    ]
    if all_flags:
        head += [
            "## Flagged methods (not a trained encoder)",
            "",
            "Their numbers are in the tables (marked ⚑) but do not measure the method:",
            "",
        ]
        head += all_flags + [""]  # fmt: skip
    md: list[str] = []
    md_summary = ["## Summary", ""]
    for part in results.parts:
        key = {"population": part.population, "modality": part.modality.value,
               "protocol": part.protocol}  # fmt: skip
        flags = part.flags()
        labels = METRIC_LABELS if part.protocol == "default" else AUTHORS_LABELS
        rows += [{**key, **r} for r in part.rows]
        curves += [{**key, **r} for r in part.curves]
        noise += [{**key, **r} for r in part.noise]
        weighting += [{**key, **r} for r in part.weighting]
        training += [{**key, "flag": "", **r} for r in part.training]
        evidence += [{"population": part.population, "modality": part.modality.value, "pid": pid,
                      "favorite_pairs_removed": v["removed"], "pairs_with_favorite": v["with_favorite"]}
                     for pid, v in part.favorite_pairs.items()]  # fmt: skip
        by = _by(part)
        for (m, d, metric), vals in sorted(
            by.items(), key=lambda kv: (kv[0][2], kv[0][0], kv[0][1])
        ):
            mean, sem, n = _stat(list(vals.values()))
            summary.append({**key, "method": m, "dim": d, "metric": metric, "mean": mean,
                            "sem": sem, "n": n, "flag": flags.get((m, d), "")})  # fmt: skip
        title = _title(part)
        md += [f"## {title}", ""] + [f"- {n}" for n in part.notes] + [""]
        if flags:
            md += ["Flagged (⚑):", ""] + [
                f"- {m} d={d}: {w}" for (m, d), w in sorted(flags.items())
            ]
            md.append("")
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
                md += [f"### {labels[metric]}", "", t, ""]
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
        md += _anova_md(part, by, key, anova_rows, tests_rows)
        for metric, dim, label in (("auc", min(_dims(part)), "simplicity/minimality (AUC)"),
                                   ("tpa_test", part.completeness_dim, "completeness (held-out)")):  # fmt: skip
            best, tests = _tests(part, by, metric, dim)
            if best is None:
                continue
            for t in tests:
                tests_rows.append({**key, "family": "best-vs-each", "metric": metric, "dim": dim,
                                   **t.__dict__})  # fmt: skip
            worse = [f"{t.a} (p_bonf = {t.p_bonferroni:.3g})" for t in tests]
            md_summary.append(f"- **{title}**, {label} at d={dim}: best **{best}**"
                              f"{' ⚑' if (best, dim) in flags else ''} "
                              f"({tests[0].mean_b:.3f}); vs " + ", ".join(worse))  # fmt: skip
        for img in _plots(part, by, out):
            md += [f"![{img}]({img})", ""]
    sbs = side_by_side(results)
    if any(p.protocol != "default" for p in results.parts) and sbs:
        md_summary += ["", "### Protocols side by side", "", sbs]
    md = head + md_summary + [""] + md
    base = ["population", "modality", "protocol"]
    _csv(out / "results.csv", rows, base + ["method", "dim", "pid", "signal", "metric", "value"])
    _csv(out / "summary.csv", summary,
         base + ["method", "dim", "metric", "mean", "sem", "n", "flag"])  # fmt: skip
    _csv(out / "curves.csv", curves,
         base + ["method", "dim", "variant", "query", "alignment", "sem"])  # fmt: skip
    _csv(out / "noise.csv", noise, base + ["method", "eps", "pid", "final_alignment"])
    _csv(out / "weighting.csv", weighting,
         base + ["method", "dim", "pid", "auc_unweighted", "auc_weighted"])  # fmt: skip
    tcols = base + ["method", "dim", "epochs_run", "best_epoch", "val_triplet_acc",
                    "initial_val_triplet_acc", "steps", "train_seconds", "train_wall_seconds",
                    "n_train_sets", "flag", "config"]  # fmt: skip
    _csv(out / "training.csv", training, tcols)
    _csv(out / "evidence.csv", evidence,
         ["population", "modality", "pid", "favorite_pairs_removed", "pairs_with_favorite"])  # fmt: skip
    _csv(out / "tests.csv", tests_rows,
         base + ["family", "metric", "dim", "a", "b", "mean_a", "mean_b", "t", "p", "p_bonferroni", "n"])  # fmt: skip
    _csv(out / "anova.csv", anova_rows,
         base + ["metric", "effect", "F", "df_num", "df_den", "p", "n"])  # fmt: skip
    meta = {
        "settings": results.settings.to_json(),
        "skipped": results.skipped,
        "seconds": results.seconds,
        "cpu_seconds": results.cpu_seconds,
        "started": results.started,
        "finished": results.finished,
        "merged_from": results.merged_from,
        "command": command,
    }
    paths.atomic_write_text(out / "settings.json", json.dumps(meta, indent=2, default=str))
    paths.atomic_write_text(out / "report.md", "\n".join(md) + "\n")
    paths.atomic_write_text(
        out / "results.json", json.dumps(results_to_json(results), default=float)
    )
    return {p.name: p for p in out.iterdir() if p.is_file()}


def _anova_md(
    part: ModalityResult, by: dict, key: dict[str, str], anova_rows: list, tests_rows: list
) -> list[str]:
    """The AUC's two-way repeated-measures ANOVA and its Bonferroni post-hoc tests (Markdown)."""
    cells = {(m, d): v for (m, d, metric), v in by.items() if metric == "auc"}
    try:
        table = rm_anova(cells)
    except (ValueError, np.linalg.LinAlgError) as exc:  # e.g. a degenerate (constant) design
        return [f"Repeated-measures ANOVA not computed ({exc}).", ""]
    if not table:
        return []
    anova_rows += [{**key, "metric": "auc", **r} for r in table]
    post = posthoc_tests(cells)
    tests_rows += [{**key, "family": "posthoc", "metric": "auc", "dim": d, **t.__dict__}
                   for d, t in post]  # fmt: skip
    n = int(table[0]["n"])
    lines = [f"### AUC: repeated-measures ANOVA (algorithm × dimension, {n} participants)", "",
             "| effect | F | df | p |", "|---|---|---|---|"]  # fmt: skip
    for r in table:
        lines.append(f"| {r['effect']} | {float(r['F']):.2f} | {float(r['df_num']):.0f}, "
                     f"{float(r['df_den']):.0f} | {float(r['p']):.3g} |")  # fmt: skip
    lines.append("")
    by_dim: dict[int, list] = defaultdict(list)
    for d, t in post:
        by_dim[d].append(t)
    lines.append(f"Post-hoc (paired t-tests of the best method at each d against every other, "
                 f"Bonferroni × {len(post)}):")  # fmt: skip
    lines.append("")
    for d, ts in sorted(by_dim.items()):
        sig = [f"{t.a} ({t.p_bonferroni:.2g})" for t in ts if t.p_bonferroni < 0.05]
        lines.append(f"- d={d}: best **{ts[0].b}** ({ts[0].mean_b:.3f}); p_bonf < .05 against: "
                     + (", ".join(sig) if sig else "none"))  # fmt: skip
    return lines + [""]


def results_to_json(results: EvalResults) -> dict[str, Any]:
    """Every number of a run as plain JSON (``--merge`` reads it back)."""
    return {
        "settings": results.settings.to_json(),
        "skipped": results.skipped,
        "seconds": results.seconds,
        "cpu_seconds": results.cpu_seconds,
        "started": results.started,
        "finished": results.finished,
        "merged_from": results.merged_from,
        "parts": [
            {
                "population": p.population, "modality": p.modality.value, "rows": p.rows, "curves": p.curves,
                "noise": p.noise, "training": p.training, "weighting": p.weighting, "notes": p.notes,
                "completeness_dim": p.completeness_dim, "protocol": p.protocol,
                "favorite_pairs": p.favorite_pairs,
            }
            for p in results.parts
        ],
    }  # fmt: skip


def merge_results(folders: list[Path]) -> EvalResults:
    """Join runs (e.g. method subsets run in parallel) into one; settings of the first, with the
    union of methods, dims and protocols. Participants and seeds must match across runs (same
    settings).

    The merged wall time is the span from the earliest start to the latest end (runs side by
    side overlap; never their sum), NaN when a run lacks its times; CPU time is the sum.

    A method is taken from the first run that has it: simulated runs all add ``oracle``, and
    method subsets may overlap, so later copies of a method's rows (the same numbers again,
    or another run's) are left out rather than counted twice.

    Raises:
        KuriError: a folder without ``results.json``.
    """

    loaded = []
    for f in folders:
        path = Path(f) / "results.json"
        if not path.is_file():
            raise KuriError(f"--merge {f}: no results.json (not an evaluate output folder)")
        try:
            loaded.append(json.loads(path.read_text()))
        except (OSError, ValueError) as exc:
            raise KuriError(f"--merge {path}: not readable JSON ({exc})") from None
    s0 = dict(loaded[0]["settings"])
    s0["modalities"] = tuple(parse_modality(m) for m in s0["modalities"])
    known = {f.name for f in dataclasses.fields(TrainSettings)}
    s0["train"] = TrainSettings(**{k: v for k, v in s0["train"].items() if k in known})
    for k in ("populations", "methods", "dims", "noise_eps", "protocols"):
        if k in s0:
            s0[k] = tuple(s0[k])
    methods = tuple(dict.fromkeys(m for d in loaded for m in d["settings"]["methods"]))
    dims = tuple(sorted({x for d in loaded for x in d["settings"]["dims"]}))
    protos = tuple(
        dict.fromkeys(p for d in loaded for p in d["settings"].get("protocols", ["default"]))
    )
    settings = dataclasses.replace(EvalSettings(**s0), methods=methods, dims=dims, protocols=protos)
    starts = [d.get("started") for d in loaded]
    ends = [d.get("finished") for d in loaded]
    span = (
        float(max(ends) - min(starts))  # type: ignore[type-var, operator]
        if all(x is not None for x in starts + ends)
        else float("nan")
    )
    out = EvalResults(
        settings,
        seconds=span,
        cpu_seconds=float(sum(d.get("cpu_seconds") or 0.0 for d in loaded)),
        started=min(starts) if all(x is not None for x in starts) else None,  # type: ignore[type-var]
        finished=max(ends) if all(x is not None for x in ends) else None,  # type: ignore[type-var]
        merged_from=[{"folder": str(f), "wall_seconds": d["seconds"],
                      "cpu_seconds": d.get("cpu_seconds")} for f, d in zip(folders, loaded, strict=True)],
    )  # fmt: skip
    by_key: dict[tuple[str, str, str], ModalityResult] = {}
    owner: dict[tuple[tuple[str, str, str], Any], int] = {}
    """(part, method) → the run its rows are taken from (the first with results of it)."""
    for i, d in enumerate(loaded):
        for p in d["parts"]:
            key = (p["population"], p["modality"], p.get("protocol", "default"))
            for r in p["rows"]:
                owner.setdefault((key, r["method"]), i)
    for i, d in enumerate(loaded):
        out.skipped += [s for s in d["skipped"] if s not in out.skipped]
        for p in d["parts"]:
            proto = p.get("protocol", "default")
            key = (p["population"], p["modality"], proto)
            if key not in by_key:
                by_key[key] = ModalityResult(p["population"], parse_modality(p["modality"]),
                                             notes=list(p["notes"]), completeness_dim=p["completeness_dim"],
                                             protocol=proto)  # fmt: skip
                out.parts.append(by_key[key])
            mr = by_key[key]
            for name in ("rows", "curves", "noise", "training", "weighting"):
                getattr(mr, name).extend(
                    r for r in p[name] if owner.setdefault((key, r.get("method")), i) == i
                )
            mr.favorite_pairs.update(p.get("favorite_pairs", {}))
            mr.notes += [n for n in p["notes"] if n not in mr.notes]
    # tables list methods in the order of their rows: the usual order, not the runs'
    order = {m: i for i, m in enumerate(dict.fromkeys((*ALL_METHODS, *methods)))}
    for mr in out.parts:
        mr.rows.sort(key=lambda r: order.get(r["method"], len(order)))
    return out
