"""Both backends: position control within the velocity limits, tracking and agreement."""

from __future__ import annotations

import numpy as np
import pytest

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.builtin.kinetic import KineticSource
from kuri_customizer.library.records import (
    JOINT_MAX,
    JOINT_MIN,
    JOINT_NEUTRAL,
    JOINT_VELOCITY_LIMIT,
)
from kuri_customizer.robot.backends import BACKENDS, SimBackend, make_backend
from kuri_customizer.robot.check import AGREEMENT_BOUND, REFERENCE_BOUND, check_behavior, track
from kuri_customizer.robot.trajectory import feasibility, rms

# Study movements: feasible 0 (small shake, linear) and 1030 (look up + right, blink); over the
# limits 2 (small shake, elastic: 3.3 rad/s), 1337 and 327 (large shake + nod, elastic: 10 rad/s).
IDS = (0, 1030, 2, 1337, 327)


@pytest.fixture(scope="module")
def movements() -> dict[int, object]:
    src = KineticSource()
    entries = src.entries()
    return {i: src.load(entries[i].recipe) for i in IDS}


@pytest.fixture(scope="module", params=BACKENDS)
def backend(request: pytest.FixtureRequest):
    sim = make_backend(request.param)
    yield sim
    sim.close()


def test_backend_protocol(backend) -> None:
    assert isinstance(backend, SimBackend)
    backend.reset(np.array([0.2, -0.3, 0.3]))
    assert np.allclose(backend.joint_positions(), [0.2, -0.3, 0.3], atol=1e-6)
    assert np.allclose(backend.joint_velocities(), 0, atol=1e-6)
    backend.reset()
    assert np.allclose(backend.joint_positions(), JOINT_NEUTRAL, atol=1e-6)


def test_velocity_limits_and_ranges_are_respected(backend) -> None:
    backend.reset([0.0, 0.0, 0.0])
    dt = 1 / 30
    q = []
    for _ in range(40):  # a far-away, out-of-range target: the head ramps at the limit
        backend.set_targets([3.0, -3.0, 3.0])
        backend.step(dt)
        q.append(backend.joint_positions())
    path = np.array(q)
    speed = np.abs(np.diff(path, axis=0)) / dt
    assert (speed <= JOINT_VELOCITY_LIMIT * 1.05).all()
    assert speed[1:10, 0].mean() == pytest.approx(2.0, rel=0.05)  # moving at the limit
    assert np.allclose(path[-1], [JOINT_MAX[0], JOINT_MIN[1], JOINT_MAX[2]], atol=0.01)
    assert (path >= JOINT_MIN - 0.01).all() and (path <= JOINT_MAX + 0.01).all()


@pytest.mark.parametrize("ident", IDS)
def test_tracking_within_bounds(backend, movements, ident: int) -> None:
    result = check_behavior(backend, movements[ident], ref=f"kinetic:{ident}")
    assert (result.rms_reference <= REFERENCE_BOUND).all()
    if result.feasible:
        assert (result.rms_commanded <= REFERENCE_BOUND).all()
    assert result.within_bounds
    assert result.feasible == feasibility(movements[ident]).feasible
    # The setpoint never exceeds the limits; the servo's catch-up after a sudden reversal
    # may, briefly (benchmarks/bench_robot.py: at most ~1.2x over all 2,125 movements).
    assert (result.max_speed_executed <= JOINT_VELOCITY_LIMIT * 1.25).all()


def test_infeasible_movement_deviates_from_command(movements) -> None:
    with make_backend("mujoco") as sim:
        result = check_behavior(sim, movements[327])
    assert not result.feasible
    assert result.rms_commanded[0] > 0.05  # it cannot follow the command...
    assert result.rms_reference[0] < REFERENCE_BOUND  # ...but follows the speed-limited one


def test_backends_agree(movements) -> None:
    runs = {}
    for name in BACKENDS:
        with make_backend(name) as sim:
            runs[name] = [track(sim, movements[i]).executed for i in IDS]
    for a, b in zip(*runs.values(), strict=True):
        assert (rms(a, b) <= AGREEMENT_BOUND).all()


def test_bad_inputs(backend) -> None:
    with pytest.raises(ValidationError, match="3 finite joint values"):
        backend.set_targets([0.0, 1.0])
    with pytest.raises(ValidationError, match="3 finite"):
        backend.reset([np.nan, 0, 0])
    with pytest.raises(ValidationError, match="positive"):
        backend.step(0.0)
    with pytest.raises(ValidationError, match="unknown 'gazebo'"):
        make_backend("gazebo")
