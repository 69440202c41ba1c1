"""What the other layers read from the behavior library, as structural types.

:class:`~kuri_customizer.library.catalog.Library` satisfies all three; the tests' in-memory
libraries satisfy the one their code under test reads. Each adds to the one before:

- :class:`BehaviorReader`: records and data by reference (an export bundle);
- :class:`LibraryReader`: plus every ref of a modality and the builtin sources' versions
  (features, priors, evaluation);
- :class:`LibraryCatalog`: plus search, tags, counts, thumbnails and collections (the app).

Code that builds or imports (``source``, ``execute``, transactions) takes the concrete
``Library``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, Protocol

from kuri_customizer.library.records import Behavior, BehaviorData
from kuri_customizer.names import BehaviorRef, Modality


class BehaviorReader(Protocol):
    """Records and data by reference."""

    @property
    def version(self) -> str:
        """Fingerprint of every source's and collection's version (keys feature caches)."""
        ...

    def get(self, ref: BehaviorRef | str) -> Behavior:
        """The record of ``ref`` (NotFoundError when unknown)."""
        ...

    def load(self, ref: BehaviorRef | str) -> BehaviorData:
        """The data (frames, samples or trajectory) of ``ref``."""
        ...


class LibraryReader(BehaviorReader, Protocol):
    """Records and data of whole modalities."""

    def get_many(self, refs: Iterable[BehaviorRef | str]) -> list[Behavior]:
        """Records of ``refs`` in the given order."""
        ...

    def refs(self, modality: Modality | str, *, collection: str | None = None) -> list[BehaviorRef]:
        """Every behavior of ``modality``, builtin first."""
        ...

    def source_version(self, collection: str, modality: Modality | str) -> str | None:
        """Stored version of one (collection, modality), None when never built (picks the
        shipped model and features of the builtin library)."""
        ...


class LibraryCatalog(LibraryReader, Protocol):
    """The whole read surface: search, tags, counts, thumbnails and collections."""

    def count(
        self, modality: Modality | str | None = None, *, collection: str | None = None
    ) -> int:
        """Number of behaviors (of one modality and/or collection)."""
        ...

    def search(
        self,
        query: str = "",
        *,
        modality: Modality | str | None = None,
        tags: Sequence[str] = (),
        collection: str | None = None,
        limit: int = ...,
    ) -> list[Behavior]:
        """Ranked full-text search with filters."""
        ...

    def all_tags(
        self, modality: Modality | str, *, collection: str | None = None
    ) -> list[tuple[str, int]]:
        """(tag, count) of ``modality``, most frequent first."""
        ...

    def thumbnail(self, ref: BehaviorRef | str) -> Path:
        """Path of the PNG summary of ``ref``."""
        ...

    def collections(self) -> list[dict[str, Any]]:
        """One dict per (collection, modality): version, count, origin."""
        ...
