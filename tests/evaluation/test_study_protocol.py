"""Study 2's ranking protocol: trial planning, super trials, nearest neighbours, candidates."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pytest

from kuri_customizer.app.study_protocol import (
    nearest_to_exemplars,
    plan_ranking_study,
    ranking_candidates,
    super_trial_items,
)
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.library.records import JOINT_NEUTRAL, Behavior, KineticData
from kuri_customizer.names import BehaviorRef, Modality


def _refs(start: int, n: int) -> list[BehaviorRef]:
    return [BehaviorRef.builtin(Modality.KINETIC, i) for i in range(start, start + n)]


def test_plan_draws_without_repeats_and_logs_the_method():
    cands = {"a": _refs(0, 30), "b": _refs(100, 30)}
    trials = plan_ranking_study(cands, rng=np.random.default_rng(0))
    assert [t.index for t in trials] == list(range(10))
    assert [t.is_super for t in trials] == [i in (4, 9) for i in range(10)]
    items = [
        (r, c) for t in trials if not t.is_super for r, c in zip(t.refs, t.conditions, strict=True)
    ]
    assert len(items) == 40 and len({r for r, _ in items}) == 40
    assert all((r.id < 100) == (c == "a") for r, c in items)
    # round robin: both methods give 20 items, nearest first
    assert sorted(r.id for r, c in items if c == "a") == list(range(20))
    assert all(len(t.refs) == 5 for t in trials if not t.is_super)


def test_plan_skips_shared_items_and_exhausted_methods():
    shared = _refs(0, 5)
    cands = {"a": shared + _refs(5, 40), "b": shared, "c": []}
    trials = plan_ranking_study(cands, rng=np.random.default_rng(3))
    refs = [r for t in trials for r in t.refs]
    assert len(refs) == len(set(refs)) == 40
    with pytest.raises(KuriError, match="too few"):
        plan_ranking_study({"a": _refs(0, 12)}, rng=np.random.default_rng(0))
    with pytest.raises(ValidationError):
        plan_ranking_study({}, rng=np.random.default_rng(0))


def test_plan_is_seeded():
    cands = {"a": _refs(0, 30), "b": _refs(100, 30)}
    one = plan_ranking_study(cands, rng=np.random.default_rng(5))
    assert one == plan_ranking_study(cands, rng=np.random.default_rng(5))


def test_super_trial_items_are_earlier_winners():
    r = _refs(0, 50)
    answers = {t: (r[5 * t : 5 * t + 5], [f"m{t}"] * 5) for t in range(4)}
    got = super_trial_items(answers, 4)
    # best = last of each trial (ids 4, 9, 14, 19), then the runner-up of trial 3 (18)
    assert [x.id for x, _ in got] == [4, 9, 14, 19, 18]
    assert [c for _, c in got] == ["m0", "m1", "m2", "m3", "m3"]
    answers[4] = ([r[18], r[4], r[9], r[19], r[14]], ["m3", "m0", "m1", "m3", "m2"])
    for t in range(5, 9):
        answers[t] = (r[5 * t : 5 * t + 5], [f"m{t}"] * 5)
    got9 = super_trial_items(answers, 9)
    assert [x.id for x, _ in got9] == [29, 34, 39, 44, 14]
    assert got9[-1][1] == "m2"
    with pytest.raises(ValidationError, match="not answered"):
        super_trial_items({0: answers[0]}, 4)
    with pytest.raises(ValidationError, match="not a super trial"):
        super_trial_items(answers, 3)


def test_nearest_to_exemplars_cosine_round_robin():
    f = np.array(
        [[1.0, 0.0], [0.0, 1.0], [0.9, 0.1], [0.1, 0.9], [0.7, 0.7], [5.0, 0.5], [-1.0, 0.0]]
    )
    got = nearest_to_exemplars(f, [0, 1], 4)
    # nearest of 0: 5 (cos .995), of 1: 3; then 2nd: 2 for 0, 4 for 1
    assert got.tolist() == [5, 3, 2, 4]
    assert nearest_to_exemplars(f, [0], 100).tolist() == [5, 2, 4, 3, 1, 6]
    with pytest.raises(ValidationError):
        nearest_to_exemplars(f, [], 3)
    with pytest.raises(ValidationError):
        nearest_to_exemplars(f, [9], 3)


class _Lib:
    """A :class:`~kuri_customizer.library.protocols.LibraryReader` of 30 kinetic records
    (ranking_candidates reads refs and get)."""

    version = "fake-study-1"

    def __init__(self) -> None:
        words = ("nod", "shake", "spin")
        self.items = {
            r: Behavior(
                ref=r,
                name=f"{words[r.id % 3]} {r.id}",
                tags=(words[r.id % 3], f"x{r.id % 2}"),
                description="",
                source="builtin",
            )
            for r in _refs(0, 30)
        }

    def refs(self, modality: Modality | str, *, collection: str | None = None) -> list[BehaviorRef]:
        return list(self.items)

    def get(self, ref: BehaviorRef | str) -> Behavior:
        return self.items[BehaviorRef.parse(ref)]

    def get_many(self, refs: Iterable[BehaviorRef | str]) -> list[Behavior]:
        return [self.get(r) for r in refs]

    def load(self, ref: BehaviorRef | str) -> KineticData:
        self.get(ref)
        return KineticData(np.tile(JOINT_NEUTRAL, (10, 1)), rate=10.0)

    def source_version(self, collection: str, modality: Modality | str) -> str | None:
        return None


def test_ranking_candidates_random_and_tags():
    lib = _Lib()
    ex = [BehaviorRef.builtin(Modality.KINETIC, 0)]
    out = ranking_candidates(lib, ex, Modality.KINETIC, rng=np.random.default_rng(0), k=10)
    assert set(out) == {"random", "tags"}
    assert ex[0] not in out["random"] and len(set(out["random"])) == 10
    # id 0 is (nod, x0): the same tags are ids 6, 12, 18, 24 (id % 6 == 0)
    assert [r.id % 6 for r in out["tags"][:4]] == [0, 0, 0, 0]
    again = ranking_candidates(lib, ex, Modality.KINETIC, rng=np.random.default_rng(0), k=10)
    assert again == out
    with pytest.raises(KuriError, match="none of the designers"):
        ranking_candidates(lib, [BehaviorRef("study", Modality.KINETIC, 999)], "kinetic",
                           rng=np.random.default_rng(0))  # fmt: skip
