"""Study-2 ranking loader and the 70/30 split."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from kuri_customizer.errors import KuriError
from kuri_customizer.evaluation.ranking import (
    load_rankings,
    participant_pairs,
    split_pairs,
    trial_pairs,
)
from kuri_customizer.names import Modality

HEADER = "condition,rank,signal,trial,modality,id,pid,name,time\r\n"


def _write(
    folder: Path, name: str, pid: int, trials: list[list[int]], modality: str = "kinetic"
) -> None:
    lines = [HEADER]
    for t, items in enumerate(trials):  # items worst to best; written in rank order
        for rank, ident in enumerate(items):
            lines.append(f"random,{rank},idle,{t},{modality},{ident},{pid},x,0\r\n")
    (folder / name).write_text("".join(lines), newline="")


def _fixture(tmp_path: Path) -> Path:
    res = tmp_path / "ranking" / "results"
    res.mkdir(parents=True)
    trials = [[5 * t + k for k in range(5)] for t in range(10)]
    _write(res, "3idle.csv", 3, trials)
    _write(res, "0idle.csv", 0, trials, modality="visual")  # the pilot: skipped
    return tmp_path


def test_trial_pairs_hand_computed() -> None:
    np.testing.assert_array_equal(trial_pairs([7, 8, 9]), [[7, 8], [7, 9], [8, 9]])
    assert trial_pairs(range(5)).shape == (10, 2)


def test_loader_on_fixture(tmp_path: Path) -> None:
    parts = load_rankings(_fixture(tmp_path))
    assert [p.pid for p in parts] == [3]
    p = parts[0]
    assert p.modality is Modality.KINETIC
    assert p.trials[0] == (0, 1, 2, 3, 4)
    assert p.favorite == 49
    pairs = participant_pairs(p)
    assert pairs.shape == (100, 2)
    assert all(a < b for a, b in pairs)  # later in rank order is preferred


def test_loader_rejects_a_bad_file(tmp_path: Path) -> None:
    root = _fixture(tmp_path)
    (root / "ranking" / "results" / "4idle.csv").write_text(
        HEADER + "random,9,idle,0,kinetic,1,4,x,0\r\n"
    )
    with pytest.raises(KuriError, match="4idle.csv"):
        load_rankings(root)
    with pytest.raises(KuriError, match="ranking results not found"):
        load_rankings(tmp_path / "nowhere")


def test_split_never_leaks() -> None:
    pairs = participant_pairs([[5 * t + k for k in range(5)] for t in range(10)])
    seen_test = []
    for seed in range(20):
        s = split_pairs(pairs, rng=np.random.default_rng(seed))
        assert len(s.train) == 70 and len(s.test) == 30
        assert not set(s.train) & set(s.test)
        assert sorted(np.concatenate([s.train, s.test]).tolist()) == list(range(100))
        seen_test.append(tuple(s.test))
    assert len(set(seen_test)) == 20  # different seeds, different splits
    again = split_pairs(pairs, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(again.test, np.array(seen_test[3]))


def test_real_rankings(study_dir: Path) -> None:
    parts = load_rankings(study_dir)
    assert len(parts) == 42
    assert Counter(p.modality for p in parts) == {m: 14 for m in Modality}
    assert all(participant_pairs(p).shape == (100, 2) for p in parts)
    kin = load_rankings(study_dir, modality=Modality.KINETIC)
    assert len(kin) == 14 and all(0 <= i < 2125 for p in kin for i in p.items)
    # super ranking: trial 9 holds the winner of trial 4
    assert all(p.trials[4][-1] in p.trials[9] for p in parts)
