"""The builtin source of each modality, in one table the catalog and the build share."""

from __future__ import annotations

from typing import Any

from kuri_customizer.library.builtin.auditory import AuditorySource
from kuri_customizer.library.builtin.kinetic import KineticSource
from kuri_customizer.library.builtin.visual import VisualSource
from kuri_customizer.names import Modality

SOURCE_CLASSES: dict[Modality, type] = {
    Modality.VISUAL: VisualSource,
    Modality.AUDITORY: AuditorySource,
    Modality.KINETIC: KineticSource,
}
"""The generator class of each builtin modality."""


def make_source(modality: Modality) -> Any:
    """A new builtin source of ``modality`` (a :class:`~.base.BuiltinSource`)."""
    return SOURCE_CLASSES[modality]()
