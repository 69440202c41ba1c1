"""The store: SQLite of every user event (users, sessions, searches, presented sets, tries,
query answers, rankings, finalizations, page state), with ordered schema migrations.

    from kuri_customizer.store import Store
    store = Store.open(data_dir)
    store.finalize("alice", "idle", "kinetic", "kinetic:1337")
"""

from kuri_customizer.store.records import (
    CONTEXTS,
    Event,
    Finalization,
    PresentedSet,
    QueryAnswer,
    Ranking,
    User,
)
from kuri_customizer.store.schema import SCHEMA_VERSION
from kuri_customizer.store.store import Store, validate_user_name

__all__ = [
    "CONTEXTS",
    "SCHEMA_VERSION",
    "Event",
    "Finalization",
    "PresentedSet",
    "QueryAnswer",
    "Ranking",
    "Store",
    "User",
    "validate_user_name",
]
