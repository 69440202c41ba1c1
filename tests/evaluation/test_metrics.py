"""Each metric against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation import metrics as m


def test_preference_accuracy_hand_computed() -> None:
    rewards = np.array([0.0, 1.0, 2.0, 2.0])
    pairs = np.array([[0, 1], [1, 2], [2, 1], [2, 3]])  # right, right, wrong, tie
    assert m.preference_accuracy(rewards, pairs) == pytest.approx((1 + 1 + 0 + 0.5) / 4)


@given(st.lists(st.floats(-5, 5), min_size=2, max_size=10))
@settings(max_examples=50, deadline=None)
def test_swapping_every_pair_gives_one_minus_accuracy(values: list[float]) -> None:
    r = np.array(values)
    pairs = np.array([[i, j] for i in range(len(r)) for j in range(len(r)) if i != j])
    acc = m.preference_accuracy(r, pairs)
    assert m.preference_accuracy(r, pairs[:, ::-1]) == pytest.approx(1 - acc)


def test_alignment_mean_of_sample_cosines() -> None:
    w_true = np.array([1.0, 0.0])
    samples = np.array([[1.0, 0.0], [0.0, 2.0], [-3.0, 0.0]])  # cos 1, 0, -1
    assert m.alignment(samples, w_true) == pytest.approx(0.0)
    assert m.alignment(samples, w_true, np.array([2.0, 1.0, 1.0])) == pytest.approx(0.25)
    # authors' variant: cosine of the (weighted) mean (-2/3, 2/3) -> -1/sqrt(2)
    assert m.alignment_of_mean(samples, w_true) == pytest.approx(-1 / np.sqrt(2))


def test_alignment_differs_from_cosine_of_mean() -> None:
    w_true = np.array([1.0, 0.0])
    samples = np.array([[1.0, 1.0], [1.0, -1.0]])
    assert m.alignment(samples, w_true) == pytest.approx(1 / np.sqrt(2))
    assert m.alignment_of_mean(samples, w_true) == pytest.approx(1.0)


def test_curve_auc_trapezoid_normalized() -> None:
    assert m.curve_auc(np.array([0.0, 1.0])) == pytest.approx(0.5)
    assert m.curve_auc(np.array([0.0, 0.5, 1.0, 1.0])) == pytest.approx((0.25 + 0.75 + 1.0) / 3)
    assert m.curve_auc(np.full(101, 0.3)) == pytest.approx(0.3)
    with pytest.raises(KuriError):
        m.curve_auc(np.array([1.0]))


def test_query_order_cycles_through_training_pairs() -> None:
    q = m.query_order(70, n_queries=100, rng=np.random.default_rng(0))
    assert q.shape == (100,)
    assert sorted(q[:70].tolist()) == list(range(70))
    assert len(set(q[70:].tolist())) == 30
    again = m.query_order(70, n_queries=100, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(q, again)


def test_nearest_exemplar_cosine() -> None:
    fav = np.array([1.0, 1.0])
    ex = np.array([[1.0, 0.0], [0.0, -1.0], [2.0, 2.1]])
    expected = (2 + 2.1) / (np.sqrt(2) * np.sqrt(4 + 2.1**2))
    assert m.nearest_exemplar_cosine(fav, ex) == pytest.approx(expected)
    assert m.nearest_exemplar_cosine(fav, ex[:1]) == pytest.approx(1 / np.sqrt(2))


def test_cosine_of_zero_vector_is_zero() -> None:
    assert m.cosine(np.zeros(3), np.ones(3)) == 0.0


def test_feature_noise_scale_and_seed() -> None:
    f = np.zeros((2000, 4))
    assert np.array_equal(m.add_feature_noise(f, 0.0, rng=np.random.default_rng(0)), f)
    noisy = m.add_feature_noise(f, 0.2, rng=np.random.default_rng(0))
    assert noisy.std() == pytest.approx(0.2, rel=0.05)
    np.testing.assert_array_equal(noisy, m.add_feature_noise(f, 0.2, rng=np.random.default_rng(0)))


def test_time_weights_i_over_n() -> None:
    np.testing.assert_allclose(m.time_weights([30.0, 10.0, 20.0, 40.0]), [0.75, 0.25, 0.5, 1.0])
    assert m.time_weights([]).shape == (0,)


def test_paired_tests_match_scipy_and_bonferroni() -> None:
    from scipy import stats

    rng = np.random.default_rng(0)
    base = rng.normal(size=12)
    scores = {
        "a": base + 1.0 + 0.1 * rng.normal(size=12),
        "b": base + 0.05 * rng.normal(size=12),
        "c": base + 0.02 * rng.normal(size=12),
    }
    tests = m.paired_tests(scores, against="c")
    assert [(t.a, t.b) for t in tests] == [("a", "c"), ("b", "c")]
    ref = stats.ttest_rel(scores["a"], scores["c"])
    assert tests[0].t == pytest.approx(ref.statistic)
    assert tests[0].p == pytest.approx(ref.pvalue)
    assert tests[0].p_bonferroni == pytest.approx(min(1.0, 2 * ref.pvalue))
    all_pairs = m.paired_tests(scores)
    assert len(all_pairs) == 3
    assert all(t.p_bonferroni == pytest.approx(min(1.0, 3 * t.p)) for t in all_pairs)


def test_paired_tests_identical_scores() -> None:
    t = m.paired_tests({"a": [1.0, 2.0, 3.0], "b": [1.0, 2.0, 3.0]})[0]
    assert t.p == 1.0 and t.t == 0.0
    with pytest.raises(KuriError, match="one score per participant"):
        m.paired_tests({"a": [1.0], "b": [1.0, 2.0]})


def test_rm_anova_matches_the_one_way_formula_and_finds_an_effect() -> None:
    from kuri_customizer.evaluation.metrics import rm_anova

    rng = np.random.default_rng(3)
    n, methods = 12, ["a", "b", "c"]
    subject = rng.normal(0, 1, n)
    y = {m: subject + rng.normal(0, 0.5, n) + (0.8 if m == "b" else 0.0) for m in methods}
    cells = {(m, 8): {f"p{i}": float(y[m][i]) for i in range(n)} for m in methods}
    (row,) = rm_anova(cells)
    Y = np.stack([y[m] for m in methods], axis=1)  # (n, k)
    g = Y.mean()
    ss_m = n * ((Y.mean(0) - g) ** 2).sum()
    ss_s = len(methods) * ((Y.mean(1) - g) ** 2).sum()
    ss_e = ((Y - g) ** 2).sum() - ss_m - ss_s
    f = (ss_m / 2) / (ss_e / (2 * (n - 1)))
    assert row["effect"] == "method" and row["F"] == pytest.approx(f)
    assert (row["df_num"], row["df_den"]) == (2, 22) and float(row["p"]) < 1e-3
    # two-way: a method effect, no dimension effect; participants missing a cell are left out
    cells2 = {(m, d): {f"p{i}": float(y[m][i] + rng.normal(0, 0.5)) for i in range(n)}
              for m in methods for d in (8, 16)}  # fmt: skip
    del cells2[("a", 16)]["p0"]
    rows = {r["effect"]: r for r in rm_anova(cells2)}
    assert set(rows) == {"method", "dim", "method:dim"} and rows["method"]["n"] == n - 1
    assert float(rows["method"]["p"]) < 0.01 and float(rows["dim"]["p"]) > 0.01


def test_posthoc_tests_are_bonferroni_over_every_dim() -> None:
    from kuri_customizer.evaluation.metrics import posthoc_tests

    rng = np.random.default_rng(4)
    cells = {(m, d): {f"p{i}": float(rng.normal(1.0 if m == "b" else 0.0, 0.3)) for i in range(8)}
             for m in "abc" for d in (8, 32)}  # fmt: skip
    post = posthoc_tests(cells)
    assert len(post) == 4 and {d for d, _ in post} == {8, 32}
    assert all(t.b == "b" and t.p_bonferroni == pytest.approx(min(1.0, 4 * t.p)) for _, t in post)
