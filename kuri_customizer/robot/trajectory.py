"""From a behavior's samples to 30 Hz joint targets, and what a real Kuri could do with them.

Resampling (stated once, used everywhere): the samples of a :class:`KineticData` are joined by
**straight lines on their own times** (``np.interp`` per joint; the study's 50 samples sit on
``linspace(0, 5, 50)``, 0.102 s apart) and read at the control ticks ``t_k = k / control_hz``,
k = 0 … ⌊duration · control_hz⌋ (151 ticks for a 5 s movement at 30 Hz); a last tick at the
final sample is added when the duration is not a multiple of the period. Targets are clipped to
the working ranges (``JOINT_MIN``/``JOINT_MAX``).

The velocity-limited reference is the commanded trajectory passed through the speed limits:
``r_0 = q_start`` and ``r_k = r_{k-1} + clip(c_k − r_{k-1}, ±v_max · Δt_k)``. It is exactly
what the backends' setpoint generators produce, so the executed trajectory is compared with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.records import (
    JOINT_LABELS,
    JOINT_MAX,
    JOINT_MIN,
    JOINT_VELOCITY_LIMIT,
    KineticData,
)

CONTROL_HZ = 30.0
"""Default rate of joint targets (Hz)."""
_EPS = 1e-9


def validate_kinetic(data: KineticData, *, name: str = "trajectory") -> KineticData:
    """Check shape, finiteness and increasing times; return ``data`` unchanged.

    Raises:
        ValidationError: naming ``name`` and what was expected.
    """
    traj = np.asarray(data.trajectory)
    if traj.ndim != 2 or traj.shape[1] != 3:
        raise ValidationError(
            f"{name}: expected shape (T, 3) [pan, tilt, eyelids], got {traj.shape}"
        )
    if len(traj) < 1:
        raise ValidationError(f"{name}: no samples")
    if not np.isfinite(traj).all():
        raise ValidationError(f"{name}: contains NaN or infinite joint values")
    if data.times is None and not (np.isfinite(data.rate) and data.rate > 0):
        raise ValidationError(f"{name}: rate must be a positive number of samples per second")
    t = np.asarray(data.t, dtype=np.float64)
    if t.shape != (len(traj),):
        raise ValidationError(f"{name}: times have shape {t.shape}, expected ({len(traj)},)")
    if not np.isfinite(t).all() or (len(t) > 1 and (np.diff(t) <= 0).any()):
        raise ValidationError(f"{name}: sample times must be finite and strictly increasing")
    return data


def control_times(duration_s: float, control_hz: float = CONTROL_HZ) -> np.ndarray:
    """Tick times (K,) in seconds from 0 to ``duration_s`` inclusive."""
    n = int(np.floor(duration_s * control_hz + 1e-6))
    t = np.arange(n + 1, dtype=np.float64) / control_hz
    if duration_s - t[-1] > 1e-6:
        t = np.append(t, duration_s)
    return t


def resample(data: KineticData, control_hz: float = CONTROL_HZ) -> tuple[np.ndarray, np.ndarray]:
    """Commanded targets at the control ticks (linear interpolation, clipped to the ranges).

    Returns:
        ``(times (K,), targets (K, 3))``: seconds from the behavior's first sample, radians.
    """
    validate_kinetic(data)
    src_t = np.asarray(data.t, dtype=np.float64) - float(data.t[0])
    traj = np.asarray(data.trajectory, dtype=np.float64)
    times = control_times(float(src_t[-1]), control_hz)
    targets = np.column_stack([np.interp(times, src_t, traj[:, j]) for j in range(3)])
    return times, np.clip(targets, JOINT_MIN, JOINT_MAX)


def velocity_limited(
    times: np.ndarray,
    commanded: np.ndarray,
    *,
    start: np.ndarray | None = None,
    vmax: np.ndarray = JOINT_VELOCITY_LIMIT,
) -> np.ndarray:
    """The commanded trajectory (K, 3) passed through the speed limits, starting at ``start``.

    ``start`` defaults to the first commanded sample. Returns (K, 3) radians.
    """
    ref = np.empty_like(commanded, dtype=np.float64)
    ref[0] = commanded[0] if start is None else start
    for k in range(1, len(commanded)):
        step = vmax * (times[k] - times[k - 1])
        ref[k] = ref[k - 1] + np.clip(commanded[k] - ref[k - 1], -step, step)
    return ref


@dataclass(frozen=True)
class Feasibility:
    """Whether a movement is within what Kuri can do, judged on its own samples."""

    max_speed: np.ndarray
    """(3,) rad/s: the steepest straight segment between samples, per joint."""
    speed_violation: np.ndarray
    """(3,) bool: max_speed above ``JOINT_VELOCITY_LIMIT``."""
    range_violation: np.ndarray
    """(3,) bool: some sample outside [JOINT_MIN, JOINT_MAX] (more than 1e-6 rad)."""

    @property
    def feasible(self) -> bool:
        """No speed and no range violation."""
        return not (self.speed_violation.any() or self.range_violation.any())

    def violations(self) -> list[str]:
        """Short labels such as ``pan speed 3.1 rad/s`` or ``tilt range``."""
        out = []
        for j, label in enumerate(JOINT_LABELS):
            if self.speed_violation[j]:
                out.append(f"{label} speed {self.max_speed[j]:.2f} rad/s")
            if self.range_violation[j]:
                out.append(f"{label} range")
        return out


def feasibility(data: KineticData) -> Feasibility:
    """Speed and range check of a movement's samples."""
    validate_kinetic(data)
    traj = np.asarray(data.trajectory, dtype=np.float64)
    t = np.asarray(data.t, dtype=np.float64)
    if len(traj) > 1:
        speed = (np.abs(np.diff(traj, axis=0)) / np.diff(t)[:, None]).max(axis=0)
    else:
        speed = np.zeros(3)
    return Feasibility(
        max_speed=speed,
        speed_violation=speed > JOINT_VELOCITY_LIMIT + _EPS,
        range_violation=np.asarray(
            ((traj < JOINT_MIN - 1e-6) | (traj > JOINT_MAX + 1e-6)).any(axis=0)
        ),
    )


def rms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Root-mean-square difference per joint of two (K, 3) trajectories → (3,)."""
    return np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2, axis=0))
