"""Recipe attributes and the bag-of-tags baseline."""

from __future__ import annotations

import numpy as np

from kuri_customizer.evaluation.attributes import attributes_from_recipes
from kuri_customizer.learning.features.tagfeatures import tag_features


def test_recipe_attributes_one_hot_and_numeric() -> None:
    recipes = [
        {"id": 0, "glyph": "star", "tempo": 0.5, "pan": 1},
        {"id": 1, "glyph": "bell", "tempo": 1.5, "pan": 2},
        {"id": 2, "glyph": "star", "tempo": 1.0, "pan": 2},
    ]
    A, cols = attributes_from_recipes(recipes)
    assert "id" not in " ".join(cols)
    assert {"glyph=star", "glyph=bell", "pan=1", "pan=2", "tempo"} == set(cols)
    star = A[:, cols.index("glyph=star")]
    np.testing.assert_array_equal(star, [1, 0, 1])
    tempo = A[:, cols.index("tempo")]
    np.testing.assert_allclose(tempo, (np.array([0.5, 1.5, 1.0]) - 1.0) / np.std([0.5, 1.5, 1.0]))


def test_rare_categories_share_other() -> None:
    recipes = [{"c": f"v{i % 5}"} for i in range(20)]
    A, cols = attributes_from_recipes(recipes, max_categories=3)
    assert len(cols) == 4 and cols[-1] == "c=other"
    np.testing.assert_array_equal(A.sum(axis=1), np.ones(20))


def test_tag_features_unit_rows() -> None:
    F, vocab = tag_features([("a", "b"), ("a",), ("c",), ()], min_count=1)
    assert vocab[0] == "a"
    np.testing.assert_allclose(np.linalg.norm(F[:3], axis=1), 1.0)
    assert F[3].sum() == 0


def test_tag_vocabulary_does_not_depend_on_string_hashing() -> None:
    """Ties in tag counts are broken by name, not by set order (PYTHONHASHSEED varies)."""
    import os
    import subprocess
    import sys

    code = (
        "from kuri_customizer.learning.features.tagfeatures import tag_features\n"
        "tags = [tuple('abcdefgh')] * 10 + [('z',)] * 3\n"  # eight tied tags, room for three
        "print(tag_features(tags, max_tags=3)[1])\n"
    )
    outs = {
        subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "PYTHONHASHSEED": seed},
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for seed in ("1", "2", "3", "4")
    }
    assert len(outs) == 1, outs
