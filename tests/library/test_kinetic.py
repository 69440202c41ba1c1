"""The builtin kinetic library: recipe values, determinism, names and keyframes vs the study."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.builtin.kinetic import (
    KineticSource,
    load_keyframes,
    readable_study_name,
)
from kuri_customizer.library.records import JOINT_MAX, JOINT_MIN


@pytest.fixture(scope="module")
def source() -> KineticSource:
    return KineticSource()


def _id(pan: int, tilt: int, eyes: int, easing: int) -> int:
    return ((pan * 5 + tilt) * 5 + eyes) * 5 + easing


def test_counts_and_ids(source: KineticSource) -> None:
    entries = source.entries()
    assert len(entries) == 2125
    assert [e.id for e in entries] == list(range(2125))
    assert len({e.name for e in entries}) == 2125
    assert source.indices(1337) == (10, 3, 2, 2)
    with pytest.raises(ValidationError):
        source.indices(2125)


def test_deterministic(source: KineticSource) -> None:
    other = KineticSource()
    assert source.version == other.version
    for ident in (0, 7, 1337, 2124):
        a = source.load(source.entry(ident).recipe)
        b = other.load({"id": ident})
        np.testing.assert_array_equal(a.trajectory, b.trajectory)


def test_shape_rate_and_ranges(source: KineticSource) -> None:
    d = source.load({"id": 1337})
    assert d.trajectory.shape == (50, 3)
    np.testing.assert_allclose(d.t, np.linspace(0, 5, 50))
    assert d.rate == pytest.approx(49 / 5)
    allt = np.stack([source.load(e.recipe).trajectory for e in source.entries()])
    assert np.all(allt >= JOINT_MIN - 1e-12) and np.all(allt <= JOINT_MAX + 1e-12)
    np.testing.assert_allclose(allt * 100, np.round(allt * 100), atol=1e-9)  # 0.01 rad grid
    # overshooting easings hit the clip limits: "Look up" (-0.9) with back overshoots -0.92
    assert allt[:, :, 1].min() == pytest.approx(-0.92)
    # every movement starts and ends at neutral
    np.testing.assert_allclose(allt[:, 0], [[0, 0, 0.1]] * 2125, atol=0.006)
    np.testing.assert_allclose(allt[:, -1], [[0, 0, 0.1]] * 2125, atol=1e-12)


def test_every_movement_has_a_readable_name_and_keeps_its_study_string(
    source: KineticSource,
) -> None:
    labels = [readable_study_name(e.name) for e in source.entries()]
    assert all(lab is not None for lab in labels)
    assert len(set(labels)) == 2125
    assert not any("_" in str(lab) or "None" in str(lab) for lab in labels)
    assert readable_study_name("None_shake head no small_Blink_sine") == (
        "Shakes its head no, a little · blinks · smooth"
    )
    assert readable_study_name("None_None_None_lin") == "Holds its head still · steady"
    assert readable_study_name("blueLight") is None and readable_study_name("a_b_c_d") is None


def test_hand_checked_linear_look_left_small(source: KineticSource) -> None:
    ident = _id(3, 0, 0, 0)  # look left small, no tilt, no eyelids, linear
    e = source.entry(ident)
    assert e.name == "None_look left small_None_lin"
    # keyframes pan: 0 @ 0 s, 0.2 @ 2 s, 0 @ 5 s
    v = source.evaluate(ident, np.array([1.0, 2.0, 3.5, 5.0]))
    np.testing.assert_allclose(v[:, 0], [0.1, 0.2, 0.1, 0.0])
    np.testing.assert_allclose(v[:, 1], 0.0)
    np.testing.assert_allclose(v[:, 2], 0.1)
    traj = source.load(e.recipe).trajectory
    t10 = 5 * 10 / 49  # sample 10 at 1.0204 s
    assert traj[10, 0] == pytest.approx(round(0.2 * t10 / 2, 2))
    assert traj[10, 0] == pytest.approx(0.10)


def test_keyframe_boundary_belongs_to_earlier_segment(source: KineticSource) -> None:
    import pytweening

    ident = _id(9, 0, 0, 2)  # tick left (0.1, 0.3, 0.5, 0.7), elastic
    v = source.evaluate(ident, np.array([2.0]), clip=False)[0, 0]
    earlier = 0.1 + 0.2 * pytweening.easeInOutElastic(1.0)  # fraction 1 of [1 s, 2 s]
    later = 0.3 + 0.2 * pytweening.easeInOutElastic(0.0)  # fraction 0 of [2 s, 3 s]
    assert v == pytest.approx(earlier)
    assert abs(earlier - later) > 1e-4


def test_tags_and_description(source: KineticSource) -> None:
    e = source.entry(_id(3, 0, 4, 1))  # look left small, sad eyes, sine
    for tag in ("look", "left", "sad", "sleepy", "smooth"):
        assert tag in e.tags
    assert "glances left" in e.description and "smooth" in e.description
    still = source.entry(_id(16, 0, 0, 0))
    assert "still" in still.tags and "holds its head still" in still.description
    assert "nod" in source.entry(_id(0, 3, 1, 2)).tags
    assert "bouncy" in source.entry(_id(0, 3, 1, 2)).tags
    assert "blink" in source.entry(_id(0, 3, 1, 2)).tags


def test_bad_recipe(source: KineticSource) -> None:
    with pytest.raises(ValidationError):
        source.load({"nope": 1})


def test_bad_keyframes_file(tmp_path) -> None:
    bad = tmp_path / "k.json"
    bad.write_text("{not json")
    with pytest.raises(ValidationError, match="k.json"):
        load_keyframes(bad)
    bad.write_text('{"key_times_s": [1, 2]}')
    with pytest.raises(ValidationError, match="malformed"):
        load_keyframes(bad)


@pytest.mark.study
def test_names_match_study(source: KineticSource, study_dir) -> None:
    with open(study_dir / "kinetic" / "movement_names.csv", newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    assert len(rows) == 2125
    entries = source.entries()
    for _, ident, name in rows:
        assert entries[int(ident)].name == name


@pytest.mark.study
def test_keyframes_match_study_tables(study_dir) -> None:
    k = load_keyframes()
    files = {"pan": "pans.csv", "tilt": "tilts.csv", "eyelids": "eyes.csv"}
    for joint, fname in files.items():
        with open(study_dir / "kinetic" / fname, newline="") as fh:
            rows = [r for r in csv.reader(fh)][1:]
        rows = [r for r in rows if r]
        assert [p.name for p in k.tables[joint]] == [r[0] for r in rows]
        for p, r in zip(k.tables[joint], rows, strict=True):
            want = [None if c.strip() == "" else float(c) for c in r[1:5]]
            assert list(p.keys) == want, (joint, p.name)
