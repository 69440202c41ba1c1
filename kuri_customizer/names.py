"""The names used everywhere: signals, modalities and behavior references.

Signals are ``idle``, ``searching``, ``has_item`` and ``has_info``; on input the aliases
``has-item``, ``has-info`` and the study's ``has_information`` are accepted. Modalities are
``visual``, ``auditory`` and ``kinetic`` (the study's ``kinesthetic`` is accepted on input).

A behavior reference is ``MODALITY:ID`` for the built-in library (``kinetic:1337``) and
``COLLECTION/MODALITY:ID`` for an imported collection (``study/auditory:536``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum

from kuri_customizer.errors import ValidationError


class Signal(str, Enum):
    """One of the four states a Kuri signals."""

    IDLE = "idle"
    SEARCHING = "searching"
    HAS_ITEM = "has_item"
    HAS_INFO = "has_info"

    @property
    def label(self) -> str:
        """Human-readable label ("has item")."""
        return self.value.replace("_", " ")

    @property
    def description(self) -> str:
        """When the robot plays this signal."""
        return SIGNAL_DESCRIPTIONS[self]


SIGNALS: tuple[Signal, ...] = tuple(Signal)

SIGNAL_DESCRIPTIONS: dict[Signal, str] = {
    Signal.IDLE: "Plays while the robot waits with nothing to do.",
    Signal.SEARCHING: "Plays while the robot is looking for something you asked for.",
    Signal.HAS_ITEM: "Plays when the robot found the item and brings it to you.",
    Signal.HAS_INFO: "Plays when the robot has information for you and needs your attention.",
}

_SIGNAL_ALIASES: dict[str, Signal] = {
    "idle": Signal.IDLE,
    "searching": Signal.SEARCHING,
    "search": Signal.SEARCHING,
    "has_item": Signal.HAS_ITEM,
    "has-item": Signal.HAS_ITEM,
    "hasitem": Signal.HAS_ITEM,
    "has_info": Signal.HAS_INFO,
    "has-info": Signal.HAS_INFO,
    "has_information": Signal.HAS_INFO,
    "has-information": Signal.HAS_INFO,
}


class Modality(str, Enum):
    """One of the three channels a signal is made of."""

    VISUAL = "visual"
    AUDITORY = "auditory"
    KINETIC = "kinetic"


MODALITIES: tuple[Modality, ...] = tuple(Modality)

_MODALITY_ALIASES: dict[str, Modality] = {
    "visual": Modality.VISUAL,
    "video": Modality.VISUAL,
    "auditory": Modality.AUDITORY,
    "audio": Modality.AUDITORY,
    "kinetic": Modality.KINETIC,
    "kinesthetic": Modality.KINETIC,
    "movement": Modality.KINETIC,
}


def parse_signal(text: str | Signal, *, field: str = "signal") -> Signal:
    """Return the signal named by ``text`` (aliases accepted).

    Raises:
        ValidationError: naming ``field`` and the accepted values.
    """
    if isinstance(text, Signal):
        return text
    key = str(text).strip().lower()
    if key in _SIGNAL_ALIASES:
        return _SIGNAL_ALIASES[key]
    raise ValidationError(
        f"{field}: unknown signal {text!r}; expected one of idle, searching, has_item, has_info"
    )


def parse_modality(text: str | Modality, *, field: str = "modality") -> Modality:
    """Return the modality named by ``text`` (``kinesthetic`` accepted).

    Raises:
        ValidationError: naming ``field`` and the accepted values.
    """
    if isinstance(text, Modality):
        return text
    key = str(text).strip().lower()
    if key in _MODALITY_ALIASES:
        return _MODALITY_ALIASES[key]
    raise ValidationError(
        f"{field}: unknown modality {text!r}; expected one of visual, auditory, kinetic"
    )


BUILTIN = "builtin"
_COLLECTION_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_REF_RE = re.compile(r"^(?:(?P<collection>[^/:\s]+)/)?(?P<modality>[A-Za-z]+):(?P<id>-?\d+)$")


def validate_collection_name(name: str) -> str:
    """Return ``name`` if it is a valid collection name (letters, digits, ``_.-``, ≤ 64)."""
    if name == BUILTIN or not _COLLECTION_RE.match(name or ""):
        raise ValidationError(
            f"collection: invalid name {name!r}; expected 1-64 letters, digits, '_', '.', '-' "
            f"(not starting with a punctuation mark, and not {BUILTIN!r})"
        )
    return name


MAX_ID = 2**63 - 1
"""The largest behavior id (SQLite's INTEGER)."""


@dataclass(frozen=True, order=True)
class BehaviorRef:
    """A reference to one behavior: collection, modality and id within both."""

    collection: str
    """``builtin`` for the built-in library, else the imported collection's name."""
    modality: Modality
    """The behavior's modality."""
    id: int
    """Id within (collection, modality); ids are per modality."""

    @classmethod
    def parse(cls, text: str | BehaviorRef, *, field: str = "behavior") -> BehaviorRef:
        """Parse ``kinetic:1337`` or ``study/auditory:536``.

        Raises:
            ValidationError: naming ``field`` and the expected form.
        """
        if isinstance(text, BehaviorRef):
            return text
        m = _REF_RE.match(str(text).strip())
        if not m:
            raise ValidationError(
                f"{field}: {text!r} is not a behavior reference; expected MODALITY:ID "
                "(e.g. kinetic:1337) or COLLECTION/MODALITY:ID (e.g. study/auditory:536)"
            )
        modality = parse_modality(m.group("modality"), field=field)
        collection = m.group("collection") or BUILTIN
        if collection != BUILTIN:
            validate_collection_name(collection)
        ident = int(m.group("id"))
        if ident < 0:
            raise ValidationError(f"{field}: id in {text!r} must be >= 0")
        if ident > MAX_ID:
            raise ValidationError(f"{field}: id in {text!r} is too large (at most {MAX_ID})")
        return cls(collection, modality, ident)

    @classmethod
    def builtin(cls, modality: Modality | str, ident: int) -> BehaviorRef:
        """Reference to a built-in behavior."""
        return cls(BUILTIN, parse_modality(modality), int(ident))

    @property
    def is_builtin(self) -> bool:
        """True for the built-in library."""
        return self.collection == BUILTIN

    def __str__(self) -> str:
        base = f"{self.modality.value}:{self.id}"
        return base if self.is_builtin else f"{self.collection}/{base}"
