"""``kuri-customizer suggest``: ranked, explained suggestions for one user and signal.

    kuri-customizer suggest --user alice --signal idle --modality kinetic --top 5
    kuri-customizer suggest --user alice --signal has_item --json

Without ``--modality`` it lists the top K per modality and the whole-signal suggestions
(visual + auditory + kinetic triples, plus other users' finalized signals that score highest
for the user). Each line is a behavior's name, its score and why it is suggested; ``--json``
keeps the refs (and adds the names). Scores are what the list is ranked by: before any
evidence the signal's prior, then the user's tries, the population and the posterior expected
reward of the user's linear Bayesian reward, blended with the prior (see docs/preference.md).
"""

from __future__ import annotations

from typing import Annotated, Any

import typer

from kuri_customizer.cli.common import DataDirOpt, JsonOpt, print_json, resolve_data_dir
from kuri_customizer.errors import ValidationError
from kuri_customizer.names import MODALITIES, parse_modality, parse_signal


def register(app: typer.Typer) -> None:
    """Add the ``suggest`` command to ``app``."""
    app.command("suggest", help="Ranked, diverse, explained suggestions for a user and signal.")(
        suggest_cmd
    )


def _item(s: Any, name: Any) -> dict[str, Any]:
    ex = s.explanation
    return {
        "ref": str(s.ref),
        "name": name(s.ref),
        "score": round(s.score, 6),
        "uncertainty": round(s.uncertainty, 6),
        "basis": s.basis,
        "explanation": None
        if ex is None
        else {
            "ref": None if ex.ref is None else str(ex.ref),
            "similarity": round(ex.similarity, 4),
            "source": ex.source,
            "shared": list(ex.shared),
            "word": ex.word or None,
            "text": ex.render(name),
        },
    }


def suggest_cmd(
    user: Annotated[str, typer.Option("--user", "-u", help="User name.")],
    signal: Annotated[
        str, typer.Option("--signal", "-s", help="idle, searching, has_item, has_info.")
    ],
    modality: Annotated[
        str | None,
        typer.Option("--modality", "-m", help="visual, auditory or kinetic (default: all)."),
    ] = None,
    top: Annotated[int, typer.Option("--top", "-k", help="Suggestions per modality.")] = 5,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the posterior sampler.")] = 0,
    kinetic_features: Annotated[
        str | None,
        typer.Option(
            "--kinetic-features",
            help="Kinetic features to rank on: tags+text (default) or ae+tags "
            "(default: $KURI_KINETIC_FEATURES, else tags+text).",
        ),
    ] = None,
    data_dir: DataDirOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Print the suggestions."""
    from kuri_customizer.errors import KuriError
    from kuri_customizer.learning.features.textfeatures import KINETIC_FEATURES
    from kuri_customizer.learning.preference.providers import kinetic_features_name
    from kuri_customizer.learning.preference.suggest import default_suggester
    from kuri_customizer.library import open_library
    from kuri_customizer.store import Store

    if top < 1 or top > 100:
        raise ValidationError(f"--top: expected 1..100, got {top}")
    sig = parse_signal(signal, field="--signal")
    mods = [parse_modality(modality, field="--modality")] if modality else list(MODALITIES)
    if kinetic_features is not None and kinetic_features not in KINETIC_FEATURES:
        raise ValidationError(
            f"--kinetic-features: expected one of {', '.join(KINETIC_FEATURES)}, "
            f"got {kinetic_features!r}"
        )
    kinetic = kinetic_features_name(kinetic_features)
    root = resolve_data_dir(data_dir)
    store = Store.open(root)
    try:
        store.user(user, create=False)
        lib = open_library(root, build=True, progress=False)
        sug = default_suggester(store, root, lib, user=user, seed=seed, kinetic=kinetic)

        def name(ref: Any) -> str:
            try:
                return str(lib.get(ref).label)
            except KuriError:
                return str(ref)

        result: dict[str, Any] = {"user": user, "signal": sig.value, "modalities": {}}
        for m in mods:
            items = sug.suggest(sig, m, top=top)
            result["modalities"][m.value] = {
                "evidence": sug.n_evidence(sig, m),
                "suggestions": [_item(s, name) for s in items],
            }
        if modality is None:
            whole = sug.suggest_signal(sig)
            result["whole_signal"] = {
                "best": {
                    m.value: (None if s is None else str(s.ref)) for m, s in whole.best.items()
                },
                "triples": [
                    {
                        "parts": {m.value: str(r) for m, r in parts.items()},
                        "names": {m.value: name(r) for m, r in parts.items()},
                        "score": round(score, 4),
                        "why": why.render(name),
                    }
                    for (parts, score), why in zip(whole.triples, whole.why, strict=True)
                ],
                "from_users": [
                    {
                        "user": who,
                        "choices": {
                            m.value: (None if r is None else str(r)) for m, r in ch.items()
                        },
                        "names": {m.value: (None if r is None else name(r)) for m, r in ch.items()},
                        "score": round(score, 4),
                    }
                    for who, ch, score in whole.from_users
                ],
            }
    finally:
        store.close()
    if json_out:
        print_json(result)
        return
    typer.echo(f"suggestions for {user}, signal {sig.value}")
    for m, block in result["modalities"].items():
        basis = block["suggestions"][0]["basis"] if block["suggestions"] else "posterior"
        note = {
            "tries": ", no answers yet: ranked by similarity to what you tried",
            "population": ", ranked by similarity to behaviors others finalized",
            "signal": f", no evidence yet: ranked by what fits {sig.label}",
            "prior": ", no evidence and no prior: unranked",
        }.get(basis, "")
        typer.echo(f"\n{m} (evidence: {block['evidence']}{note})")
        for i, s in enumerate(block["suggestions"], 1):
            why = f"  — {s['explanation']['text']}" if s["explanation"] else ""
            typer.echo(f"  {i}. {s['name']:<40} {s['score']:+.2f}{why}")
    if "whole_signal" in result:
        typer.echo("\nwhole signals:")
        for k, t in enumerate(result["whole_signal"]["triples"], 1):
            parts = " + ".join(f"{m} “{n}”" for m, n in t["names"].items())
            typer.echo(f"  {k}. {parts}  ({t['score']:+.2f})  — {t['why']}")
        for u in result["whole_signal"]["from_users"]:
            ch = ", ".join(f"{m} {n or 'none'}" for m, n in u["names"].items())
            typer.echo(f"  {u['user']}'s signal ({u['score']:+.2f}): {ch}")
