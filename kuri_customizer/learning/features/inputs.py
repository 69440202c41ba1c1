"""Encoder inputs: what each modality's network reads, computed once per library version.

- visual: 4 frames spread over the animation, RGB, 32×32 (area-averaged), values in [0, 1],
  stacked as channels: shape (12, 32, 32). Four frames let the encoder see the motion.
- auditory: log-mel spectrogram of the first 5 s (shorter sounds padded with silence),
  64 mel bands × 64 frames, dB clipped to 80 dB below the peak and scaled to [0, 1]:
  shape (1, 64, 64). Plain numpy (no torchaudio).
- kinetic: the trajectory resampled to 50 samples over its duration, each joint mapped from
  its working range to [−1, 1]: shape (50, 3).

:func:`library_inputs` stores them as float16 under ``cache/learning/`` keyed by the library's
version, so training and embedding never re-render.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kuri_customizer import paths
from kuri_customizer.errors import KuriError, ValidationError
from kuri_customizer.library.catalog import Library
from kuri_customizer.library.records import (
    JOINT_MAX,
    JOINT_MIN,
    AuditoryData,
    BehaviorData,
    KineticData,
    VisualData,
)
from kuri_customizer.names import BehaviorRef, Modality

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader

INPUTS_VERSION = "1"
"""Bump when any preprocessing below changes (invalidates the caches)."""

VISUAL_FRAMES = 4
VISUAL_SIZE = 32
AUDIO_SECONDS = 5.0
N_MELS = 64
N_AUDIO_FRAMES = 64
KINETIC_SAMPLES = 50


def visual_input(data: VisualData) -> np.ndarray:
    """Encoder input of an animation, shape (12, 32, 32), float32 in [0, 1]."""
    import cv2

    frames = np.asarray(data.frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or len(frames) == 0:
        raise ValidationError(
            f"visual data: frames must have shape (T, H, W, 3), got {frames.shape}"
        )
    idx = (np.arange(VISUAL_FRAMES) * len(frames)) // VISUAL_FRAMES
    out = np.empty((VISUAL_FRAMES, VISUAL_SIZE, VISUAL_SIZE, 3), dtype=np.float32)
    for j, i in enumerate(idx):
        out[j] = cv2.resize(frames[i], (VISUAL_SIZE, VISUAL_SIZE), interpolation=cv2.INTER_AREA)
    return (out / 255.0).transpose(0, 3, 1, 2).reshape(3 * VISUAL_FRAMES, VISUAL_SIZE, VISUAL_SIZE)


def mel_filterbank(sample_rate: int, n_fft: int, n_mels: int = N_MELS) -> np.ndarray:
    """Triangular mel filters (HTK mel scale), shape (n_mels, n_fft // 2 + 1)."""

    def hz_to_mel(f: np.ndarray) -> np.ndarray:
        return 2595.0 * np.log10(1.0 + f / 700.0)

    def mel_to_hz(m: np.ndarray) -> np.ndarray:
        return 700.0 * (10.0 ** (m / 2595.0) - 1.0)

    fmax = sample_rate / 2.0
    mels = np.linspace(hz_to_mel(np.array(30.0)), hz_to_mel(np.array(fmax)), n_mels + 2)
    hz = mel_to_hz(mels)
    bins = np.linspace(0.0, fmax, n_fft // 2 + 1)
    fb = np.zeros((n_mels, len(bins)))
    for m in range(n_mels):
        lo, mid, hi = hz[m], hz[m + 1], hz[m + 2]
        up = (bins - lo) / max(mid - lo, 1e-9)
        down = (hi - bins) / max(hi - mid, 1e-9)
        fb[m] = np.clip(np.minimum(up, down), 0.0, None)
    return fb


def log_mel(waveform: np.ndarray, sample_rate: int) -> np.ndarray:
    """Log-mel spectrogram of the first 5 s, shape (64, 64), float32 in [0, 1]."""
    wave = np.asarray(waveform, dtype=np.float64).reshape(-1)
    if sample_rate <= 0:
        raise ValidationError(f"auditory data: sample rate must be > 0, got {sample_rate}")
    n = int(round(AUDIO_SECONDS * sample_rate))
    wave = np.pad(wave[:n], (0, max(0, n - len(wave))))
    hop = n // N_AUDIO_FRAMES
    n_fft = int(2 ** np.ceil(np.log2(max(2 * hop, 64))))
    padded = np.pad(wave, (n_fft // 2, n_fft // 2))
    starts = np.arange(N_AUDIO_FRAMES) * hop
    frames = np.stack([padded[s : s + n_fft] for s in starts]) * np.hanning(n_fft)
    power = np.abs(np.fft.rfft(frames, axis=1)) ** 2  # (frames, bins)
    mel = mel_filterbank(sample_rate, n_fft) @ power.T  # (mels, frames)
    db = 10.0 * np.log10(np.maximum(mel, 1e-10))
    db = np.maximum(db, db.max() - 80.0)
    return ((db - (db.max() - 80.0)) / 80.0).astype(np.float32)


def auditory_input(data: AuditoryData) -> np.ndarray:
    """Encoder input of a sound, shape (1, 64, 64)."""
    return log_mel(data.waveform, int(data.sample_rate))[None]


def kinetic_input(data: KineticData) -> np.ndarray:
    """Encoder input of a movement, shape (50, 3), joints scaled to [−1, 1]."""
    traj = np.asarray(data.trajectory, dtype=np.float64)
    if traj.ndim != 2 or traj.shape[1] != 3 or len(traj) == 0:
        raise ValidationError(f"kinetic data: trajectory must have shape (T, 3), got {traj.shape}")
    t = np.asarray(data.t, dtype=np.float64)
    if len(traj) == KINETIC_SAMPLES:
        res = traj
    else:
        tq = np.linspace(t[0], t[-1], KINETIC_SAMPLES)
        res = np.stack([np.interp(tq, t, traj[:, j]) for j in range(3)], axis=1)
    return (2.0 * (res - JOINT_MIN) / (JOINT_MAX - JOINT_MIN) - 1.0).astype(np.float32)


def encoder_input(modality: Modality, data: BehaviorData) -> np.ndarray:
    """The encoder input of one behavior's data (shape per modality, see the module)."""
    if modality is Modality.VISUAL and isinstance(data, VisualData):
        return visual_input(data)
    if modality is Modality.AUDITORY and isinstance(data, AuditoryData):
        return auditory_input(data)
    if modality is Modality.KINETIC and isinstance(data, KineticData):
        return kinetic_input(data)
    raise ValidationError(f"{modality.value} data: got {type(data).__name__}")


@dataclass(frozen=True)
class InputTable:
    """Encoder inputs of every behavior of one modality."""

    modality: Modality
    """The modality."""
    refs: tuple[BehaviorRef, ...]
    """Row i holds ``refs[i]``."""
    x: np.ndarray
    """Shape (N, *input shape), float16."""
    version: str = ""
    """Library version the inputs were computed from."""

    def index(self) -> dict[BehaviorRef, int]:
        """ref → row."""
        return {r: i for i, r in enumerate(self.refs)}


def table_from_data(
    modality: Modality,
    refs: Sequence[BehaviorRef],
    data: Sequence[BehaviorData],
    *,
    version: str = "",
) -> InputTable:
    """An input table from loaded behavior data (tests, small collections)."""
    x = np.stack([encoder_input(modality, d) for d in data]).astype(np.float16)
    return InputTable(modality, tuple(refs), x, version)


def _fast_loader(lib: LibraryReader, modality: Modality) -> Callable[[BehaviorRef], BehaviorData]:
    """``lib.load``, or for builtin visual items the source's small fast render (64 px, 4 frames)."""

    if modality is not Modality.VISUAL or not isinstance(lib, Library):
        return lib.load
    try:
        src = lib.source(modality)
    except KuriError:
        return lib.load

    def load(ref: BehaviorRef) -> BehaviorData:
        if ref.is_builtin:
            try:
                return src.load(lib.get(ref).recipe, size=2 * VISUAL_SIZE, n_frames=VISUAL_FRAMES)
            except TypeError:  # a source without the fast path
                pass
        return lib.load(ref)

    return load


def cache_path(data_dir: Path, modality: Modality, lib_version: str) -> Path:
    """Where :func:`library_inputs` caches a modality's inputs."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in str(lib_version))[:80]
    return (
        paths.cache_dir(Path(data_dir))
        / "learning"
        / f"inputs-{modality.value}-{safe}-v{INPUTS_VERSION}.npz"
    )


def library_inputs(
    data_dir: Path,
    lib: LibraryReader,
    modality: Modality,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> InputTable:
    """Encoder inputs of every behavior of ``modality`` in ``lib`` (all collections), cached.

    Args:
        data_dir: the user's data directory (cache under ``cache/learning/``).
        lib: an open library (``refs``, ``load``, ``get``, ``version``).
        modality: which modality.
        progress: called as ``progress(done, total)`` while computing.

    Returns:
        The table; recomputed only when ``lib.version`` changes.

    Raises:
        KuriError: a behavior cannot be loaded (named).
    """
    path = cache_path(data_dir, modality, lib.version)
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                refs = tuple(BehaviorRef.parse(r) for r in json.loads(str(z["refs"])))
                return InputTable(modality, refs, z["x"], lib.version)
        except (OSError, ValueError, KeyError):
            path.unlink(missing_ok=True)  # a corrupt cache is recomputed
    refs = tuple(lib.refs(modality))
    shape = _shape(modality)
    x = np.zeros((len(refs), *shape), dtype=np.float16)
    load = _fast_loader(lib, modality)
    for i, ref in enumerate(refs):
        try:
            x[i] = encoder_input(modality, load(ref))
        except KuriError as exc:
            raise KuriError(f"{ref}: cannot compute its encoder input ({exc})") from exc
        if progress is not None:
            progress(i + 1, len(refs))
    buf = io.BytesIO()
    np.savez(buf, x=x, refs=np.array(json.dumps([str(r) for r in refs])))
    paths.atomic_write_bytes(path, buf.getvalue())
    return InputTable(modality, refs, x, lib.version)


def _shape(modality: Modality) -> tuple[int, ...]:
    from kuri_customizer.learning.features.encoders import INPUT_SHAPES

    return INPUT_SHAPES[modality]
