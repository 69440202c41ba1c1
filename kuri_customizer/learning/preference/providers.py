"""The features the app's suggestions rank on, per modality (a :data:`FeaturesProvider`).

    provide = library_features_provider(data_dir, lib, user="alice")
    refs, feats = provide(Modality.KINETIC, Signal.IDLE)     # (N,), (N, d)

Kinetic: [tags | text] (``tags+text``, measured on the study's designers; docs/evaluation.md
"Defaults, as measured"), or [content | tags] by name. Visual and auditory: the current
encoder's content features beside the tags'.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.learning.features.shipped import default_features
from kuri_customizer.learning.features.tagfeatures import hybrid_features
from kuri_customizer.learning.features.textfeatures import KINETIC_FEATURES, tags_text_features
from kuri_customizer.names import (
    BehaviorRef,
    Modality,
    Signal,
)

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader


FeaturesProvider = Callable[[Modality, Signal], tuple[Sequence[BehaviorRef], np.ndarray]]
"""(modality, signal) → (refs in library order, features (N, d)) of the whole library."""


ENV_KINETIC = "KURI_KINETIC_FEATURES"
"""Environment variable naming the app's kinetic features (one of
:data:`~kuri_customizer.learning.features.textfeatures.KINETIC_FEATURES`; default the first)."""

_NOTICED: set[str] = set()
"""(data dir, library version)s whose fallback notice was printed in this process."""


def kinetic_features_name(name: str | None = None) -> str:
    """``name``, else ``$KURI_KINETIC_FEATURES``, else ``tags+text``; checked."""
    source = "kinetic features" if name else f"${ENV_KINETIC}"
    name = name or os.environ.get(ENV_KINETIC) or KINETIC_FEATURES[0]
    if name not in KINETIC_FEATURES:
        raise ValidationError(
            f"{source}: expected one of {', '.join(KINETIC_FEATURES)}, got {name!r}"
        )
    return name


def library_features_provider(
    data_dir: Path,
    lib: LibraryReader,
    *,
    user: str | None = None,
    tags: bool = True,
    kinetic: str | None = None,
) -> FeaturesProvider:
    """The app's features: [tags | text] for kinetic, the current encoder's next to the
    tags' for the other modalities (by default).

    Kinetic (``kinetic`` = ``tags+text``, the default, measured on the study's designers:
    docs/evaluation.md "Defaults, as measured"): :func:`kuri_customizer.learning.features.
    textfeatures.tags_text_features`, the built-in behaviors' text rows shipped, an imported
    collection's computed with the text model; without the text model an imported kinetic
    collection falls back to [content | tags] with a one-line notice on stderr.
    ``kinetic="ae+tags"`` (or ``$KURI_KINETIC_FEATURES``) keeps [content | tags].

    Content features are :func:`kuri_customizer.learning.features.embeddings.library_embeddings` (the
    user's CLEA model once trained, else the population's, else the self-supervised
    default). With ``tags`` they are joined by a 32-d latent-semantic embedding of the tags
    (:func:`kuri_customizer.learning.features.tagfeatures.hybrid_features`), so a preference for an
    attribute the content features do not separate (a "bell" sound) is still learnable.
    The same array is returned while neither part changes (the Suggester keys on identity).
    """
    kinetic_name = kinetic_features_name(kinetic)
    memo: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # modality → (content, hybrid)
    text_memo: dict[
        str, tuple[Sequence[BehaviorRef], np.ndarray]
    ] = {}  # lib version → [tags | text]
    no_text: set[str] = set()  # lib versions whose text block needs the missing text model

    def provide(modality: Modality, signal: Signal) -> tuple[Sequence[BehaviorRef], np.ndarray]:
        tkey = f"{modality.value}:{lib.version}"
        if tags and modality is Modality.KINETIC and kinetic_name == "tags+text":
            if tkey in text_memo:
                return text_memo[tkey]
            if tkey not in no_text:
                try:
                    refs_t, both_t = tags_text_features(lib, modality)
                except KuriError as exc:  # an imported collection and no text model
                    no_text.add(tkey)
                    if f"{data_dir}:{tkey}" not in _NOTICED:  # once per data dir and library
                        _NOTICED.add(f"{data_dir}:{tkey}")
                        print(f"notice: kinetic features are [ae | tags], not tags+text ({exc})",
                              file=sys.stderr)  # fmt: skip
                else:
                    both_t.setflags(write=False)
                    text_memo[tkey] = (refs_t, both_t)
                    return refs_t, both_t
        fast = default_features(data_dir, lib, modality, user=user)  # no torch on a fresh install
        if fast is not None:
            refs, content = fast
        else:
            from kuri_customizer.learning.features.embeddings import library_embeddings

            refs, content = library_embeddings(data_dir, lib, modality, user=user, signal=signal)
        if not tags:
            return refs, content

        key = f"{modality.value}:{lib.version}"
        hit = memo.get(key)
        if hit is None or hit[0] is not content:
            both = hybrid_features(refs, content, lib, modality)
            both.setflags(write=False)
            hit = memo[key] = (content, both)
        return refs, hit[1]

    return provide
