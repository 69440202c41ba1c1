"""Run kinetic behaviors through a backend faster than real time and measure the tracking.

    from kuri_customizer.robot.check import track, check_behavior
    result = check_behavior(backend, data)          # BehaviorCheck
    result.rms_reference, result.within_bounds

Bounds (issue 3): the executed trajectory stays within ``REFERENCE_BOUND`` RMS per joint of
the velocity-limited reference on every behavior, and within the same bound of the commanded
trajectory itself on the feasible ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kuri_customizer.library.records import KineticData
from kuri_customizer.robot.backends import make_backend
from kuri_customizer.robot.backends.base import SimBackend
from kuri_customizer.robot.trajectory import (
    CONTROL_HZ,
    Feasibility,
    feasibility,
    resample,
    rms,
    velocity_limited,
)

REFERENCE_BOUND = 0.02
"""rad RMS per joint: executed vs velocity-limited reference (and vs commanded if feasible)."""
AGREEMENT_BOUND = 0.03
"""rad RMS per joint: MuJoCo vs pybullet executed trajectories."""


@dataclass(frozen=True)
class Tracking:
    """One behavior executed on a backend; every array has K rows, one per control tick."""

    times: np.ndarray
    """(K,) seconds."""
    commanded: np.ndarray
    """(K, 3) radians: the resampled, range-clipped behavior."""
    reference: np.ndarray
    """(K, 3) radians: ``commanded`` through the speed limits."""
    executed: np.ndarray
    """(K, 3) radians: measured joint positions after each tick."""


def track(backend: SimBackend, data: KineticData, *, control_hz: float = CONTROL_HZ) -> Tracking:
    """Execute ``data`` on ``backend`` (reset to its first sample), as fast as possible."""
    times, commanded = resample(data, control_hz)
    backend.reset(commanded[0])
    executed = np.empty_like(commanded)
    executed[0] = backend.joint_positions()
    for k in range(1, len(times)):
        backend.set_targets(commanded[k])
        backend.step(float(times[k] - times[k - 1]))
        executed[k] = backend.joint_positions()
    reference = velocity_limited(times, commanded, start=executed[0])
    return Tracking(times, commanded, reference, executed)


@dataclass(frozen=True)
class BehaviorCheck:
    """The verdict for one behavior on one backend."""

    ref: str
    """Behavior reference (or a file name for an imported trajectory)."""
    feasibility: Feasibility
    """Speed and range violations of the behavior's own samples."""
    rms_reference: np.ndarray
    """(3,) rad: executed vs velocity-limited reference."""
    rms_commanded: np.ndarray
    """(3,) rad: executed vs commanded."""
    max_commanded: np.ndarray
    """(3,) rad: largest absolute deviation executed vs commanded."""
    max_speed_executed: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) rad/s: fastest executed motion between two control ticks."""

    @property
    def feasible(self) -> bool:
        """Within Kuri's ranges and speed limits."""
        return self.feasibility.feasible

    @property
    def within_bounds(self) -> bool:
        """Tracking within REFERENCE_BOUND (also vs commanded when feasible)."""
        ok = bool((self.rms_reference <= REFERENCE_BOUND).all())
        if self.feasible:
            ok = ok and bool((self.rms_commanded <= REFERENCE_BOUND).all())
        return ok

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "ref": self.ref,
            "feasible": self.feasible,
            "violations": self.feasibility.violations(),
            "max_speed": [round(float(x), 4) for x in self.feasibility.max_speed],
            "rms_reference": [round(float(x), 5) for x in self.rms_reference],
            "rms_commanded": [round(float(x), 5) for x in self.rms_commanded],
            "max_commanded": [round(float(x), 5) for x in self.max_commanded],
            "max_speed_executed": [round(float(x), 4) for x in self.max_speed_executed],
            "within_bounds": self.within_bounds,
        }


def check_behavior(
    backend: SimBackend, data: KineticData, *, ref: str = "", control_hz: float = CONTROL_HZ
) -> BehaviorCheck:
    """Track ``data`` and compare the executed trajectory with the reference and the command."""
    result = track(backend, data, control_hz=control_hz)
    return judge(result, feasibility(data), ref=ref)


def judge(result: Tracking, feas: Feasibility, *, ref: str = "") -> BehaviorCheck:
    """The metrics of a :class:`Tracking`."""
    if len(result.times) > 1:
        speed = np.abs(np.diff(result.executed, axis=0)) / np.diff(result.times)[:, None]
        max_speed = speed.max(axis=0)
    else:
        max_speed = np.zeros(3)
    return BehaviorCheck(
        ref=ref,
        feasibility=feas,
        rms_reference=rms(result.executed, result.reference),
        rms_commanded=rms(result.executed, result.commanded),
        max_commanded=np.abs(result.executed - result.commanded).max(axis=0),
        max_speed_executed=max_speed,
    )


@dataclass(frozen=True)
class CheckSummary:
    """Counts and error statistics over many behaviors."""

    count: int
    feasible: int
    within_bounds: int
    median_rms_reference: np.ndarray
    """(3,) rad."""
    p95_rms_reference: np.ndarray
    """(3,) rad."""
    max_rms_reference: np.ndarray
    """(3,) rad."""
    max_rms_commanded_feasible: np.ndarray
    """(3,) rad, over the feasible behaviors (zeros if none)."""
    max_speed_executed: np.ndarray
    """(3,) rad/s: fastest executed motion between ticks over all behaviors."""

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "count": self.count,
            "feasible": self.feasible,
            "infeasible": self.count - self.feasible,
            "within_bounds": self.within_bounds,
            "median_rms_reference": self.median_rms_reference.round(5).tolist(),
            "p95_rms_reference": self.p95_rms_reference.round(5).tolist(),
            "max_rms_reference": self.max_rms_reference.round(5).tolist(),
            "max_rms_commanded_feasible": self.max_rms_commanded_feasible.round(5).tolist(),
            "max_speed_executed": self.max_speed_executed.round(4).tolist(),
        }


def summarize(checks: list[BehaviorCheck]) -> CheckSummary:
    """Aggregate per-behavior checks (at least one)."""
    ref = np.array([c.rms_reference for c in checks]).reshape(-1, 3)
    feas = [c.rms_commanded for c in checks if c.feasible]
    return CheckSummary(
        count=len(checks),
        feasible=sum(c.feasible for c in checks),
        within_bounds=sum(c.within_bounds for c in checks),
        median_rms_reference=np.median(ref, axis=0) if len(ref) else np.zeros(3),
        p95_rms_reference=np.percentile(ref, 95, axis=0) if len(ref) else np.zeros(3),
        max_rms_reference=ref.max(axis=0) if len(ref) else np.zeros(3),
        max_rms_commanded_feasible=np.max(feas, axis=0) if feas else np.zeros(3),
        max_speed_executed=np.max([c.max_speed_executed for c in checks], axis=0),
    )


def executed_pose_at(data: KineticData, t: float, *, backend: str = "mujoco") -> np.ndarray:
    """Joint positions (3,) the simulated head reaches ``t`` seconds into ``data``."""

    sim = make_backend(backend)
    try:
        result = track(sim, data)
    finally:
        sim.close()
    tt = float(np.clip(t, result.times[0], result.times[-1]))
    return np.array([np.interp(tt, result.times, result.executed[:, j]) for j in range(3)])
