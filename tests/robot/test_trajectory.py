"""Resampling for 30 Hz control, the velocity-limited reference and the feasibility check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.records import JOINT_MAX, JOINT_MIN, JOINT_VELOCITY_LIMIT, KineticData
from kuri_customizer.robot.trajectory import (
    control_times,
    feasibility,
    resample,
    velocity_limited,
)


def study_like(values: np.ndarray) -> KineticData:
    """50 samples over 5 s, as the study's movements."""
    return KineticData(trajectory=values, rate=9.8, times=np.linspace(0, 5, len(values)))


def test_control_times_cover_the_duration() -> None:
    t = control_times(5.0, 30.0)
    assert len(t) == 151 and t[0] == 0 and t[-1] == pytest.approx(5.0)
    t2 = control_times(1.01, 30.0)
    assert t2[-1] == pytest.approx(1.01) and np.all(np.diff(t2) > 0)


def test_resample_is_linear_interpolation_on_sample_times() -> None:
    traj = np.zeros((50, 3))
    traj[:, 0] = np.linspace(0, 0.49, 50)  # a ramp: interpolation reproduces it exactly
    times, targets = resample(study_like(traj))
    assert np.allclose(targets[:, 0], times * 0.49 / 5.0)
    assert targets[0, 0] == 0 and targets[-1, 0] == pytest.approx(0.49)


def test_resample_clips_to_working_ranges() -> None:
    traj = np.tile([5.0, -5.0, 5.0], (10, 1))
    _, targets = resample(KineticData(trajectory=traj, rate=10.0))
    assert np.allclose(targets, [JOINT_MAX[0], JOINT_MIN[1], JOINT_MAX[2]])


joint_values = st.lists(
    st.tuples(
        *(st.floats(float(lo), float(hi)) for lo, hi in zip(JOINT_MIN, JOINT_MAX, strict=True))
    ),
    min_size=2,
    max_size=30,
)


@settings(max_examples=60, deadline=None)
@given(joint_values)
def test_reference_respects_limits_and_follows_feasible_commands(rows: list) -> None:
    traj = np.array(rows)
    data = KineticData(trajectory=traj, rate=10.0)
    times, cmd = resample(data)
    ref = velocity_limited(times, cmd)
    speed = np.abs(np.diff(ref, axis=0)) / np.diff(times)[:, None]
    assert (speed <= JOINT_VELOCITY_LIMIT + 1e-9).all()
    if feasibility(data).feasible:
        assert np.allclose(ref, cmd, atol=1e-9)


def test_feasibility_flags_speed_and_range() -> None:
    traj = np.zeros((3, 3))
    traj[1, 0] = 0.5  # 5 rad/s at 10 Hz
    f = feasibility(KineticData(trajectory=traj, rate=10.0))
    assert not f.feasible and f.speed_violation.tolist() == [True, False, False]
    assert f.violations() == ["pan speed 5.00 rad/s"]
    traj2 = np.zeros((3, 3))
    traj2[1, 1] = 0.5  # tilt above +0.29
    f2 = feasibility(KineticData(trajectory=traj2, rate=1.0))
    assert f2.range_violation.tolist() == [False, True, False] and "tilt range" in f2.violations()


def test_study_library_has_945_movements_over_the_speed_limit() -> None:
    from kuri_customizer.library.builtin.kinetic import KineticSource

    src = KineticSource()
    flagged = sum(not feasibility(src.load(e.recipe)).feasible for e in src.entries())
    assert flagged == 945


@pytest.mark.parametrize(
    "data, message",
    [
        (KineticData(trajectory=np.zeros((5, 2)), rate=10.0), "expected shape"),
        (KineticData(trajectory=np.full((5, 3), np.nan), rate=10.0), "NaN"),
        (KineticData(trajectory=np.zeros((5, 3)), rate=0.0), "rate"),
        (
            KineticData(trajectory=np.zeros((3, 3)), rate=1.0, times=np.array([0, 2.0, 1.0])),
            "increasing",
        ),
    ],
)
def test_bad_trajectories_are_rejected(data: KineticData, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        resample(data)
