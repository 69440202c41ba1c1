"""The contract every built-in source implements (kinetic, visual, auditory)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from kuri_customizer.library.records import BehaviorData
from kuri_customizer.names import Modality


@dataclass(frozen=True)
class BuiltinEntry:
    """One generated behavior before it enters the catalog."""

    id: int
    """Stable id within the modality (0..N-1, the same on every install)."""
    name: str
    """Short display name."""
    tags: tuple[str, ...]
    """Lower-case search tags derived from the recipe."""
    description: str
    """One-line description derived from the recipe."""
    recipe: dict = field(default_factory=dict)
    """JSON-serialisable parameters; ``source.load(recipe)`` reproduces the data."""
    duration_s: float = 0.0
    """Length in seconds."""


class BuiltinSource(Protocol):
    """A deterministic generator of one modality's built-in behaviors."""

    modality: Modality
    version: str
    """Changes whenever generated data would change (bump it with the recipe code)."""

    def entries(self) -> list[BuiltinEntry]:
        """All entries, ordered by id; cheap (no rendering)."""
        ...

    def load(self, recipe: dict) -> BehaviorData:
        """Render/synthesize the data of one entry from its recipe."""
        ...
