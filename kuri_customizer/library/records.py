"""Plain data of the behavior library: records and the three kinds of behavior data."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kuri_customizer.library.builtin.kinetic_keyframes import readable_study_name
from kuri_customizer.names import BehaviorRef, Modality


@dataclass(frozen=True)
class Behavior:
    """One behavior of the library (built in or imported)."""

    ref: BehaviorRef
    """Stable reference (``kinetic:1337``, ``study/auditory:536``)."""
    name: str
    """Short display name."""
    tags: tuple[str, ...]
    """Lower-case search tags."""
    description: str
    """One-line description."""
    source: str
    """``builtin`` or the path of the imported file."""
    recipe: dict = field(default_factory=dict, compare=False, hash=False)
    """How to produce the data: generator parameters (builtin) or file path + options."""
    duration_s: float = 0.0
    """Length of the behavior in seconds (0 for a still)."""

    @property
    def modality(self) -> Modality:
        """The behavior's modality."""
        return self.ref.modality

    @property
    def label(self) -> str:
        """The name a person reads: for a study head movement (``None_nod_Blink_lin``) the words
        of its keyframes and easing (``Nods · blinks · steady``), else :attr:`name`."""
        if self.ref.modality is Modality.KINETIC:
            return readable_study_name(self.name) or self.name
        return self.name

    @property
    def study_name(self) -> str | None:
        """The study's string when :attr:`label` differs from :attr:`name` (a detail), else None."""
        return self.name if self.label != self.name else None


@dataclass(frozen=True)
class VisualData:
    """An animation for the chest screen."""

    frames: np.ndarray
    """Shape (T, H, W, 3), uint8 RGB."""
    fps: float
    """Frames per second."""

    @property
    def duration_s(self) -> float:
        """Seconds the animation lasts once."""
        return len(self.frames) / self.fps


@dataclass(frozen=True)
class AuditoryData:
    """A sound."""

    waveform: np.ndarray
    """Shape (N,), float32 mono in [-1, 1]."""
    sample_rate: int
    """Samples per second."""

    @property
    def duration_s(self) -> float:
        """Seconds the sound lasts."""
        return len(self.waveform) / self.sample_rate


@dataclass(frozen=True)
class KineticData:
    """A head and eyelid movement."""

    trajectory: np.ndarray
    """Shape (T, 3), radians, columns [pan, tilt, eyelids]; sample i at time i / rate."""
    rate: float
    """Samples per second (the study's movements: 50 samples over 5 s → 9.8 Hz)."""
    times: np.ndarray | None = None
    """Optional explicit sample times, shape (T,), seconds; overrides ``rate`` spacing."""

    @property
    def t(self) -> np.ndarray:
        """Sample times in seconds, shape (T,)."""
        if self.times is not None:
            return self.times
        return np.arange(len(self.trajectory), dtype=np.float64) / self.rate

    @property
    def duration_s(self) -> float:
        """Time of the last sample."""
        return float(self.t[-1]) if len(self.trajectory) else 0.0


BehaviorData = VisualData | AuditoryData | KineticData

# Working ranges of Kuri's head joints (radians; docs/robot.md, "The model"): the ones the
# robot's own software uses and the study's movement library clips to.
JOINT_NAMES: tuple[str, str, str] = ("head_1_joint", "head_2_joint", "eyelids_joint")
JOINT_LABELS: tuple[str, str, str] = ("pan", "tilt", "eyelids")
JOINT_MIN = np.array([-0.78, -0.92, -0.16])
JOINT_MAX = np.array([0.78, 0.29, 0.41])
JOINT_NEUTRAL = np.array([0.0, 0.0, 0.1])
JOINT_VELOCITY_LIMIT = np.array([2.0, 2.0, 10.0])
"""rad/s: pan, tilt, eyelids (the original description's limits)."""
