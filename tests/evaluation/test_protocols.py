"""The two protocols: the default one keeps favorite pairs out of the training evidence; the
authors-code one rebuilds the published pipeline's choices."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from kuri_customizer.evaluation import authors_code, protocol
from kuri_customizer.evaluation.protocol import EvalParticipant
from kuri_customizer.evaluation.ranking import load_rankings, participant_pairs
from kuri_customizer.names import Modality, Signal


def _study_participants(study_dir: Path) -> list[EvalParticipant]:
    """Every study-2 participant, items as their study ids (rows of an id-indexed matrix)."""
    return [
        EvalParticipant(
            f"study:{p.pid}", p.signal, p.modality, participant_pairs(p), p.favorite, ()
        )
        for p in load_rankings(study_dir)
    ]


def test_no_favorite_pair_in_the_default_evidence(study_dir: Path) -> None:
    parts = _study_participants(study_dir)
    assert len(parts) == 42
    removed = []
    for part in parts:
        for seed in range(3):
            ev = protocol.split_evidence(part, seed)
            assert not (ev.train == part.favorite).any()  # no favorite pair is evidence
            assert len(ev.train) + ev.removed == 70 and len(ev.test) == 30
            kept = protocol.split_evidence(part, seed, drop_favorite=False)
            assert np.array_equal(kept.test, ev.test)  # the same split; test pairs untouched
            assert (kept.train == part.favorite).any(axis=1).sum() == ev.removed
            removed.append(ev.removed)
    # the favorite wins every trial-9 pair and the pairs of the trials it won before
    assert min(removed) >= 1 and 5 < np.mean(removed) < 15
    assert any((protocol.split_evidence(p, 0).test == p.favorite).any() for p in parts)


def test_learners_are_given_only_the_evidence() -> None:
    rng = np.random.default_rng(0)
    trials = [list(rng.permutation(40)[:5]) for _ in range(10)]
    pairs = participant_pairs(trials)
    fav = int(trials[-1][-1])
    part = EvalParticipant("sim:1", Signal.IDLE, Modality.KINETIC, pairs, fav, (0, 1))
    seen: list[np.ndarray] = []

    def wins_fitter(F: np.ndarray, train: np.ndarray, seed: int) -> np.ndarray:
        """A real (if simple) reward: how often each item won in the pairs it is given."""
        seen.append(train)
        return np.bincount(train[:, 1], minlength=len(F)).astype(float)

    F = rng.standard_normal((40, 4))
    sc = protocol.score_participant(F, part, seeds=[0, 1], fit=wins_fitter, n_queries=5,
                                    n_particles=32)  # fmt: skip
    assert len(seen) == 2 and all(not (s == fav).any() for s in seen)
    assert sc.favorite_pairs_removed > 0
    old = protocol.score_participant(F, part, seeds=[0, 1], fit=wins_fitter, n_queries=5,
                                     n_particles=32, drop_favorite=False)  # fmt: skip
    assert (seen[-1] == fav).any() and old.favorite_pairs_removed == 0


def test_cut_auc_is_trapz_up_to_the_peak() -> None:
    m = np.array([0.0, 0.2, 0.5, 0.4, 0.9, 0.1])
    assert authors_code.cut_auc(m) == pytest.approx(np.trapezoid(m[:5], dx=0.01))
    assert authors_code.cut_auc(np.array([0.0, -0.1, -0.2])) == 0.0
    assert authors_code.cut_auc(np.linspace(0, 1, 71)) == pytest.approx(0.35)
    # argmax takes the first maximum: a curve flat at its peak is cut there
    assert authors_code.cut_auc(np.r_[0.0, np.ones(70)]) == pytest.approx(0.005)


def test_unit_ball_samples_fill_the_ball() -> None:
    s = authors_code.unit_ball(10_000, 8)
    r = np.linalg.norm(s, axis=1)
    assert s.shape == (10_000, 8) and r.max() <= 1.0
    # uniform in the ball: P(r ≤ t) = t^d
    assert np.mean(r <= 0.9) == pytest.approx(0.9**8, abs=0.02)
    assert np.array_equal(s, authors_code.unit_ball(10_000, 8))  # fixed


def test_authors_alignment_curve_learns_a_consistent_user() -> None:
    rng = np.random.default_rng(1)
    F = rng.standard_normal((30, 8))
    w = F[0]
    pairs = []
    for _ in range(70):  # answers of a noiseless user whose taste is Φ(item 0)
        i, j = rng.choice(30, 2, replace=False)
        pairs.append([i, j] if F[j] @ w > F[i] @ w else [j, i])
    curve = authors_code.alignment_curve(F, np.array(pairs), w, authors_code.unit_ball(10_000, 8))
    assert curve.shape == (71,) and curve[0] == 0.0
    assert curve[-1] > 0.8 and authors_code.cut_auc(curve) > 0.4
    # the learner reads raw features: scaling Φ changes the posterior (β = 1, no normalization)
    scaled = authors_code.alignment_curve(
        0.1 * F, np.array(pairs), w, authors_code.unit_ball(10_000, 8)
    )
    assert scaled[-1] < curve[-1]


def test_orderings_replay_the_same_pairs_and_are_averaged() -> None:
    rng = np.random.default_rng(3)
    F = rng.standard_normal((20, 8))
    pairs = np.array([rng.choice(20, 2, replace=False) for _ in range(12)])
    samples = authors_code.unit_ball(2_000, 8)
    orders = [rng.permutation(12) for _ in range(3)]
    many = authors_code.alignment_curves(F, pairs, F[0], samples, orders)
    for k, o in enumerate(orders):  # one cumulative pass per ordering = replaying one by one
        one = authors_code.alignment_curve(F, pairs[o], F[0], samples)
        np.testing.assert_allclose(many[k], one, atol=1e-9)
    np.testing.assert_allclose(many[:, -1], many[0, -1])  # every order ends at one posterior
    part = EvalParticipant(pid="study:1", signal=Signal.IDLE, modality=Modality.KINETIC,
                           pairs=np.array([[i, (i + 1) % 20] for i in range(20)] * 5),
                           favorite=0, exemplars=())  # fmt: skip
    sc = authors_code.score_participant(F, part, seeds=[0, 1, 2], fit=None, samples=samples,
                                        orderings=7)  # fmt: skip
    assert sc.curve.shape == (71,) and sc.auc == pytest.approx(authors_code.cut_auc(sc.curve))
    assert authors_code.ORDERINGS == 100  # the reference's 100 trials per participant


def test_reference_kinetic_encoder() -> None:
    net = authors_code.authors_net(Modality.KINETIC, 8, "clea", seed=0)
    assert net is not None
    x = torch.rand(5, 50, 3)
    a, b = net.embed(x), net.embed(x)
    # final states: mixes of tanh outputs and the random initial state (not bounded by 1: a
    # saturated update gate keeps the N(0, 1) initial state)
    assert a.shape == (5, 8) and bool(torch.isfinite(a).all())
    assert not torch.equal(a, b)  # a random initial hidden state at every call
    trunk = net.trunk
    assert isinstance(trunk, authors_code.AuthorsGRUTrunk)
    assert trunk.gru.hidden_size == 2 and trunk.gru.dropout == pytest.approx(0.2)
    assert trunk.input_scale == authors_code.INPUT_SCALE == 25.0  # radians × 25
    again = authors_code.authors_net(Modality.KINETIC, 8, "clea", seed=0)
    assert again is not None and torch.equal(again.embed(x), a)  # seeded: a run repeats
    assert authors_code.authors_net(Modality.VISUAL, 8, "clea", seed=0) is None
    vae = authors_code.authors_net(Modality.KINETIC, 16, "clea+vae", seed=0)
    assert vae is not None and vae(x, decode=True)[2] is not None


def test_both_protocols_in_one_run_and_report(tmp_path: Path, kinetic_home: Path) -> None:
    from dataclasses import replace

    from kuri_customizer.evaluation.report import side_by_side, write_report
    from kuri_customizer.evaluation.runner import run_evaluation

    from .test_budgets import TINY

    s = replace(TINY, methods=("random", "tags"), protocols=("default", "authors-code"))
    res = run_evaluation(s, data_dir=kinetic_home, study_dir=None, progress=False)
    assert [p.protocol for p in res.parts] == ["default", "authors-code"]
    default, authors = res.parts
    assert default.favorite_pairs and not authors.favorite_pairs
    curve_len = {len([c for c in p.curves if c["method"] == "random"]) for p in (authors,)}
    assert curve_len == {71}  # 70 replayed training pairs + the q = 0 point
    write_report(res, tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert "default protocol" in md and "authors-code protocol" in md
    assert "### Protocols side by side" in md and "cut at its peak" in md
    table = side_by_side(res)
    assert "| random |" in table and "authors-code: AUC" in table and "default: AUC" in table
    evidence = (tmp_path / "evidence.csv").read_text().splitlines()
    assert len(evidence) == 1 + len(default.favorite_pairs)


def test_cli_rejects_an_unknown_protocol(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from kuri_customizer.cli import main

    assert main(["evaluate", "--out", str(tmp_path), "--protocol", "paper"]) == 2
    assert "--protocol" in capsys.readouterr().err
