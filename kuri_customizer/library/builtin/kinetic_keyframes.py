"""The keyframe table of the built-in kinetic library and the readable names of its movements.

Kept apart from :mod:`kuri_customizer.library.builtin.kinetic` (which samples the movements
into :class:`~kuri_customizer.library.records.KineticData`) because the records themselves
read it: :attr:`~kuri_customizer.library.records.Behavior.label` of a study movement is its
:func:`readable_study_name`. It imports no record, so neither module imports the other's
importer.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytweening

from kuri_customizer.errors import ValidationError
from kuri_customizer.resources import behaviors_dir

KEYFRAMES_FILE = "kinetic_keyframes.json"
_JOINTS = ("pan", "tilt", "eyelids")
_EASINGS = ("linear", "easeInOutSine", "easeInOutElastic", "easeInOutBack", "easeInOutCirc")


@dataclass(frozen=True)
class Pattern:
    """One row of a keyframe table (a pan, tilt or eyelid pattern)."""

    name: str
    """The study's name of the pattern ("nothing" is written "None" in movement names)."""
    keys: tuple[float | None, ...]
    """Values at ``key_times_s`` (None = no keyframe there), radians."""
    phrase: str
    """Words for the description ("" for no movement)."""
    tags: tuple[str, ...]
    """Search tags this pattern contributes."""


@dataclass(frozen=True)
class Easing:
    """One of the five easing curves."""

    name: str
    """Short name used in movement names (lin, sine, elastic, back, circ)."""
    function: str
    """pytweening function name."""
    phrase: str
    """Words for the description."""
    tags: tuple[str, ...]
    """Search tags this easing contributes."""


@dataclass(frozen=True)
class Keyframes:
    """The whole recipe table of the kinetic library."""

    key_times_s: tuple[float, ...]
    """Times of the table's keyframes (1, 2, 3, 4 s)."""
    duration_s: float
    """Length of every movement (neutral again at this time)."""
    samples: int
    """Samples on linspace(0, duration_s, samples)."""
    decimals: int
    """Rounding of the sampled values."""
    neutral: tuple[float, float, float]
    """Neutral pose [pan, tilt, eyelids] at t = 0 and t = duration_s."""
    limits: tuple[tuple[float, float], ...]
    """(min, max) per joint, radians."""
    tables: dict[str, tuple[Pattern, ...]]
    """Patterns per joint ("pan", "tilt", "eyelids"), in id order."""
    easings: tuple[Easing, ...]
    """Easings in id order."""
    digest: str
    """Hash of the file's content (part of the source version)."""


def _fail(path: Path, what: str) -> ValidationError:
    return ValidationError(f"{path}: {what}")


def load_keyframes(path: Path | None = None) -> Keyframes:
    """Read and validate the keyframe table (default: ``behaviors/kinetic_keyframes.json``).

    Raises:
        ValidationError: naming the file and the malformed field.
    """
    path = Path(path) if path is not None else behaviors_dir() / KEYFRAMES_FILE
    try:
        raw = path.read_bytes()
        doc = json.loads(raw)
    except OSError as exc:
        raise _fail(path, f"cannot read the kinetic keyframes ({exc.strerror})") from exc
    except json.JSONDecodeError as exc:
        raise _fail(path, f"not valid JSON ({exc.msg} at line {exc.lineno})") from exc
    try:
        times = tuple(float(t) for t in doc["key_times_s"])
        tables: dict[str, tuple[Pattern, ...]] = {}
        for joint in _JOINTS:
            rows = []
            for row in doc[joint]:
                keys = tuple(None if k is None else float(k) for k in row["keys"])
                if len(keys) != len(times):
                    raise _fail(
                        path, f"{joint} pattern {row['name']!r}: expected {len(times)} keys"
                    )
                rows.append(Pattern(str(row["name"]), keys, str(row["phrase"]), tuple(row["tags"])))
            tables[joint] = tuple(rows)
        easings = tuple(
            Easing(str(e["name"]), str(e["function"]), str(e["phrase"]), tuple(e["tags"]))
            for e in doc["easings"]
        )
        for e in easings:
            if e.function not in _EASINGS:
                raise _fail(path, f"easing {e.name!r}: unknown function {e.function!r}")
        neutral = tuple(float(doc["neutral"][j]) for j in _JOINTS)
        limits = tuple((float(doc["limits"][j][0]), float(doc["limits"][j][1])) for j in _JOINTS)
        return Keyframes(
            key_times_s=times,
            duration_s=float(doc["duration_s"]),
            samples=int(doc["samples"]),
            decimals=int(doc["decimals"]),
            neutral=(neutral[0], neutral[1], neutral[2]),
            limits=limits,
            tables=tables,
            easings=easings,
            digest=hashlib.sha256(raw).hexdigest()[:12],
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise _fail(path, f"malformed kinetic keyframes ({type(exc).__name__}: {exc})") from exc


def _easing_fn(name: str) -> Callable[[float], float]:

    return getattr(pytweening, name)


_EASING_WORDS = {"lin": "steady", "sine": "smooth", "elastic": "bouncy", "back": "overshooting",
                 "circ": "snappy"}  # fmt: skip


@functools.lru_cache(maxsize=1)
def _study_table() -> dict[str, str]:
    """Every study movement name of the built-in table → its readable name."""
    k = load_keyframes()
    out: dict[str, str] = {}
    for pan in k.tables["pan"]:
        for tilt in k.tables["tilt"]:
            for eyes in k.tables["eyelids"]:
                for easing in k.easings:
                    study = "_".join(
                        [_study_name(tilt.name), _study_name(pan.name), _study_name(eyes.name),
                         easing.name]
                    )  # fmt: skip
                    out[study] = readable_name(pan, tilt, eyes, easing)
    return out


def readable_name(pan: Pattern, tilt: Pattern, eyes: Pattern, easing: Easing) -> str:
    """A name a person reads, built from the keyframe patterns and the easing.

    >>> from kuri_customizer.library.builtin.kinetic import readable_study_name
    >>> readable_study_name("None_shake head no small_Blink_sine")
    'Shakes its head no, a little · blinks · smooth'
    """
    motions = [p.phrase for p in (pan, tilt) if p.phrase] or ["holds its head still"]
    parts = [" and ".join(motions)]
    if eyes.phrase:
        parts.append(eyes.phrase)
    parts.append(_EASING_WORDS.get(easing.name, easing.phrase))
    text = " · ".join(parts)
    return text[:1].upper() + text[1:]


def readable_study_name(name: str) -> str | None:
    """The readable name of a study movement name (``Look up_None_sad_sine``), or None when
    ``name`` is not one of the built-in table's 2,125 names."""
    if "_" not in name:
        return None
    return _study_table().get(name)


def _study_name(name: str) -> str:
    return "None" if name == "nothing" else name
