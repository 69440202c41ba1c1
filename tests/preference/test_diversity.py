"""diverse_top: maximal marginal relevance with a near-duplicate cut."""

from __future__ import annotations

import numpy as np

from kuri_customizer.learning.preference.diversity import diverse_top


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def test_score_order_without_diversity_and_no_near_duplicates() -> None:
    rng = np.random.default_rng(0)
    unit = _unit(rng.standard_normal((50, 6)))
    scores = rng.standard_normal(50)
    allowed = np.ones(50, dtype=bool)
    allowed[int(np.argmax(scores))] = False  # the best is excluded
    got = diverse_top(
        scores, unit, allowed, top=5, diversity=0.0, n_candidates=20, max_similarity=1.1
    )
    want = [int(i) for i in np.argsort(-scores) if allowed[i]][:5]
    assert got == want
    # a copy of the best allowed item is never picked next to it
    unit2 = np.vstack([unit, unit[want[0]]])
    scores2 = np.append(scores, scores[want[0]] - 1e-9)
    got2 = diverse_top(
        scores2, unit2, np.append(allowed, True), top=5, diversity=0.0, n_candidates=20,
        max_similarity=0.95,
    )  # fmt: skip
    assert 50 not in got2 and got2[0] == want[0]


def test_diversity_trades_score_for_spread_and_the_list_is_always_full() -> None:
    base = _unit(np.eye(4)[[0, 0, 0, 1, 2, 3]] + 0.2 * np.eye(6, 4))
    scores = np.array([1.0, 0.99, 0.98, 0.5, 0.4, 0.3])
    allowed = np.ones(6, dtype=bool)
    plain = diverse_top(scores, base, allowed, top=3, diversity=0.0, n_candidates=6,
                        max_similarity=1.1)  # fmt: skip
    spread = diverse_top(scores, base, allowed, top=3, diversity=0.8, n_candidates=6,
                         max_similarity=1.1)  # fmt: skip
    assert plain == [0, 1, 2]
    assert spread[0] == 0 and len({*spread} & {1, 2}) <= 1
    same = np.ones((8, 3)) / np.sqrt(3)  # nothing but copies: still 4 items
    got = diverse_top(np.arange(8.0), same, np.ones(8, dtype=bool), top=4, diversity=0.3,
                      n_candidates=2, max_similarity=0.95)  # fmt: skip
    assert got[0] == 7 and len(set(got)) == 4
