"""The built-in kinetic library: exactly the CLEA study's 2,125 head movements.

Recipe (restated in ``behaviors/kinetic_keyframes.json``): 17 pan × 5 tilt × 5 eyelid keyframe
patterns × 5 easings. Each pattern gives a joint's value at t = 1, 2, 3, 4 s (some empty); every
joint is also at its neutral value (pan 0, tilt 0, eyelids 0.1) at t = 0 and 5 s. Between two
keyframes the value follows the easing (pytweening's definitions); the movement is sampled on
``linspace(0, 5, 50)``, clipped to Kuri's working ranges and rounded to 0.01 rad.

    >>> from kuri_customizer.library.builtin.kinetic import KineticSource
    >>> src = KineticSource()
    >>> e = src.entries()[1337]
    >>> src.load(e.recipe).trajectory.shape
    (50, 3)
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.builtin.base import BuiltinEntry
from kuri_customizer.library.builtin.kinetic_keyframes import (  # noqa: F401 - and re-exported
    _JOINTS,
    KEYFRAMES_FILE,
    Easing,
    Keyframes,
    Pattern,
    _easing_fn,
    _study_name,
    load_keyframes,
    readable_name,
    readable_study_name,
)
from kuri_customizer.library.records import KineticData
from kuri_customizer.names import Modality


def joint_curve(
    keys: Sequence[float | None],
    *,
    key_times: Sequence[float],
    neutral: float,
    duration_s: float,
    easing: str,
    times: np.ndarray,
) -> np.ndarray:
    """Evaluate one joint's eased keyframe curve (not clipped, not rounded).

    Keyframes are (0, neutral), the non-empty ``keys`` at ``key_times`` and (duration, neutral).
    A time exactly on a keyframe belongs to the earlier segment (fraction 1), as in the study.

    Args:
        keys: values at ``key_times`` (None = no keyframe).
        key_times: times of ``keys``, seconds.
        neutral: the joint's value at 0 and ``duration_s``.
        duration_s: end time, seconds.
        easing: pytweening function name.
        times: sample times, shape (T,), seconds.

    Returns:
        Values, shape (T,), radians.
    """
    kt = [0.0] + [t for t, k in zip(key_times, keys, strict=True) if k is not None] + [duration_s]
    kv = [neutral] + [k for k in keys if k is not None] + [neutral]
    fn = _easing_fn(easing)
    out = np.empty(len(times), dtype=np.float64)
    seg = 0
    for i, t in enumerate(np.asarray(times, dtype=np.float64)):
        seg = 0
        while seg < len(kt) - 2 and t > kt[seg + 1]:
            seg += 1
        span = kt[seg + 1] - kt[seg]
        frac = min(max((t - kt[seg]) / span, 0.0), 1.0) if span > 0 else 1.0
        out[i] = kv[seg] + (kv[seg + 1] - kv[seg]) * fn(frac)
    return out


class KineticSource:
    """The study's 2,125 head movements, generated from the keyframe table."""

    modality = Modality.KINETIC

    def __init__(self, *, keyframes_path: Path | None = None) -> None:
        """Read the keyframe table.

        Args:
            keyframes_path: another keyframe file (default ``behaviors/kinetic_keyframes.json``).
        """
        self.keyframes = load_keyframes(keyframes_path)
        self.version = f"kinetic-1-{self.keyframes.digest}"

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Counts (pan, tilt, eyelids, easing)."""
        k = self.keyframes
        return (
            len(k.tables["pan"]),
            len(k.tables["tilt"]),
            len(k.tables["eyelids"]),
            len(k.easings),
        )

    def indices(self, ident: int) -> tuple[int, int, int, int]:
        """(pan, tilt, eyelids, easing) table indices of movement ``ident``."""
        n_pan, n_tilt, n_eye, n_ease = self.shape
        if not 0 <= ident < n_pan * n_tilt * n_eye * n_ease:
            raise ValidationError(
                f"kinetic id {ident}: expected 0..{n_pan * n_tilt * n_eye * n_ease - 1}"
            )
        rest, easing = divmod(ident, n_ease)
        rest, eyes = divmod(rest, n_eye)
        pan, tilt = divmod(rest, n_tilt)
        return pan, tilt, eyes, easing

    def entries(self) -> list[BuiltinEntry]:
        """All 2,125 entries in id order (cheap: no sampling)."""
        n_pan, n_tilt, n_eye, n_ease = self.shape
        return [self.entry(i) for i in range(n_pan * n_tilt * n_eye * n_ease)]

    def entry(self, ident: int) -> BuiltinEntry:
        """The catalog entry of movement ``ident``: study name, tags and description."""
        pi, ti, ei, gi = self.indices(ident)
        k = self.keyframes
        pan, tilt, eyes = k.tables["pan"][pi], k.tables["tilt"][ti], k.tables["eyelids"][ei]
        easing = k.easings[gi]
        name = "_".join(
            [_study_name(tilt.name), _study_name(pan.name), _study_name(eyes.name), easing.name]
        )
        still = _is_still(pan) and _is_still(tilt)
        tags: list[str] = ["head", "movement"]
        for pattern in (pan, tilt, eyes):
            tags += [t for t in pattern.tags if t not in ("still", "eyes-open")]
        if still:
            tags.append("still")
        if _is_still(eyes):
            tags.append("eyes-open")
        tags += list(easing.tags)
        motions = [p.phrase for p in (pan, tilt) if p.phrase] or ["holds its head still"]
        eye_phrase = f"; {eyes.phrase}" if eyes.phrase else ""
        description = f"Head {' and '.join(motions)}{eye_phrase}; {easing.phrase}."
        recipe = {"id": ident, "pan": pi, "tilt": ti, "eyelids": ei, "easing": gi}
        return BuiltinEntry(
            id=ident,
            name=name,
            tags=tuple(dict.fromkeys(t.lower() for t in tags)),
            description=description,
            recipe=recipe,
            duration_s=k.duration_s,
        )

    def load(self, recipe: dict) -> KineticData:
        """Sample the movement of ``recipe`` (an entry's recipe or ``{"id": N}``).

        Returns:
            KineticData with trajectory (50, 3) radians [pan, tilt, eyelids] and explicit
            sample times on linspace(0, 5, 50).
        """
        try:
            if {"pan", "tilt", "eyelids", "easing"} <= set(recipe):
                idx = (
                    int(recipe["pan"]),
                    int(recipe["tilt"]),
                    int(recipe["eyelids"]),
                    int(recipe["easing"]),
                )
            else:
                idx = self.indices(int(recipe["id"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValidationError(
                f"kinetic recipe {recipe!r}: expected an id or table indices"
            ) from exc
        traj = _sample(self.keyframes, idx)
        k = self.keyframes
        times = np.linspace(0.0, k.duration_s, k.samples)
        return KineticData(trajectory=traj, rate=(k.samples - 1) / k.duration_s, times=times)

    def evaluate(self, ident: int, times: np.ndarray, *, clip: bool = True) -> np.ndarray:
        """The unrounded curve of movement ``ident`` at arbitrary ``times`` (shape (T,)) → (T, 3)."""
        k = self.keyframes
        pi, ti, ei, gi = self.indices(ident)
        cols = [
            joint_curve(
                k.tables[j][i].keys,
                key_times=k.key_times_s,
                neutral=k.neutral[c],
                duration_s=k.duration_s,
                easing=k.easings[gi].function,
                times=np.asarray(times, dtype=np.float64),
            )
            for c, (j, i) in enumerate(zip(_JOINTS, (pi, ti, ei), strict=True))
        ]
        out = np.stack(cols, axis=1)
        if clip:
            lo = np.array([lim[0] for lim in k.limits])
            hi = np.array([lim[1] for lim in k.limits])
            out = np.clip(out, lo, hi)
        return out


def _is_still(p: Pattern) -> bool:
    return p.name == "nothing"


def _sample(k: Keyframes, idx: tuple[int, int, int, int]) -> np.ndarray:
    """Sampled, clipped, rounded trajectory (samples, 3) of table indices ``idx``."""
    times = np.linspace(0.0, k.duration_s, k.samples)
    pi, ti, ei, gi = idx
    cols = []
    for c, (joint, i) in enumerate(zip(_JOINTS, (pi, ti, ei), strict=True)):
        try:
            pattern = k.tables[joint][i]
            easing = k.easings[gi].function
        except IndexError as exc:
            raise ValidationError(
                f"kinetic recipe: {joint} index {i} or easing {gi} out of range"
            ) from exc
        curve = joint_curve(
            pattern.keys,
            key_times=k.key_times_s,
            neutral=k.neutral[c],
            duration_s=k.duration_s,
            easing=easing,
            times=times,
        )
        lo, hi = k.limits[c]
        cols.append(np.round(np.clip(curve, lo, hi), k.decimals))
    return np.stack(cols, axis=1) + 0.0  # +0.0 turns -0.0 into 0.0
