"""Why a behavior is suggested, in one line a person reads (the one place it is worded).

An :class:`Explanation` names what the suggested item resembles — a behavior this user chose,
ranked high, tried or finalized, or that another user finalized — and *in what*: the recipe
attributes the two share (motion, pitch, pan…) or else their shared tags; or, before any
evidence, which word of the signal's vocabulary it matches
(:mod:`kuri_customizer.learning.preference.priors`). :meth:`Explanation.render` turns it into text with
the behaviors' names; the app and the CLI both call it, the app through :func:`why` (which
also words "no preferences yet"). A whole signal's reason is a :class:`SignalExplanation`
(made by :func:`kuri_customizer.learning.preference.whole_signal.explain_triple`): which other users
finalized which of its parts together, and each other part's own :class:`Explanation`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from kuri_customizer.names import BehaviorRef, Modality

# Recipe attributes a person recognizes, in the order they are worth saying; per modality of
# the built-in library (imported items have none and fall back to tags).
_ASPECTS: tuple[tuple[str, str], ...] = (
    ("kind", "kind of sound"),
    ("pitch", "pitch"),
    ("timbre", "timbre"),
    ("pictogram", "icon"),
    ("motion", "motion"),
    ("palette", "colours"),
    ("pan", "side-to-side motion"),
    ("tilt", "up-down motion"),
    ("eyelids", "eyes"),
    ("easing", "timing"),
    ("tempo", "tempo"),
)
_GENERIC_TAGS = frozenset({"head", "movement", "sound", "eyes", "eyes-open", "icon"})


@dataclass(frozen=True)
class Explanation:
    """Why an item is suggested: the behavior it resembles and in what, or a signal word."""

    ref: BehaviorRef | None
    """The exemplar (None when the reason is a signal word)."""
    similarity: float
    """Cosine similarity of the two in feature space (−1..1; 0 for a signal word)."""
    source: str
    """``you chose``, ``you ranked high``, ``you tried``, ``you finalized``,
    ``finalized by NAME``, ``finalized by a study designer`` or ``signal``."""
    shared: tuple[str, ...] = ()
    """What the two have in common, most telling first ("motion", "pitch", "tag bell")."""
    word: str = ""
    """The signal words matched, comma-separated (source ``signal``)."""
    signal: str = ""
    """The signal's label (source ``signal``)."""

    @property
    def text(self) -> str:
        """One line with refs for names (see :meth:`render`)."""
        return self.render()

    def render(self, name: Callable[[BehaviorRef], str] | None = None) -> str:
        """One line for a person: ``resembles “Scan left” that you tried (same motion)``.

        Args:
            name: the display name of a behavior (default: its ref).
        """
        if self.ref is None:
            words = [w.strip() for w in self.word.split(",") if w.strip()]
            what = self.signal or "this signal"
            if len(words) > 1:
                return f"matches {' and '.join(f'“{w}”' for w in words)}, words for {what}"
            if words:
                return f"matches “{words[0]}”, a word for {what}"
            return f"fits {what}"
        label = f"“{name(self.ref)}”" if name is not None else str(self.ref)
        what = f" (same {', '.join(self.shared[:2])})" if self.shared else ""
        if self.source.startswith("you "):
            return f"resembles {label} that {self.source}{what}"
        return f"resembles {label}, {self.source}{what}"


PART_WORDS = {Modality.VISUAL: "screen", Modality.AUDITORY: "sound", Modality.KINETIC: "head"}
"""What a person calls each modality's part of a whole signal."""


@dataclass(frozen=True)
class PartReason:
    """One part of a whole signal and why it is there."""

    modality: Modality
    ref: BehaviorRef
    why: Explanation | None
    """The part's own reason (as its modality's suggestion); None: none."""
    finalized_by: tuple[str, ...] = ()
    """Other users who finalized this very part for the signal (with no other of its parts)."""


@dataclass(frozen=True)
class SignalExplanation:
    """Why a whole signal (one part per modality) is suggested."""

    parts: tuple[PartReason, ...]
    """Its parts, in modality order."""
    together: tuple[tuple[tuple[str, ...], tuple[BehaviorRef, ...]], ...] = ()
    """(users, parts): other users who finalized these two or more of its parts together."""
    signal: str = ""
    """The signal's label."""

    @property
    def text(self) -> str:
        """One line with refs for names (see :meth:`render`)."""
        return self.render()

    def render(self, name: Callable[[BehaviorRef], str] | None = None) -> str:
        """One line: ``bo and cy finalized this sound and head together; the screen
        resembles “Star spin” that you tried (same colours)`` (parts by their role: the
        line above it names them)."""
        clauses: list[str] = []
        covered: set[BehaviorRef] = set()
        for users, refs in self.together:
            if len(refs) == len(self.parts):
                clauses.append(f"{_who(users)} finalized this very signal")
            else:
                roles = _and([PART_WORDS[r.modality] for r in refs])
                clauses.append(f"{_who(users)} finalized this {roles} together")
            covered.update(refs)
        for p in self.parts:
            role = PART_WORDS[p.modality]
            if p.ref in covered:
                if p.finalized_by:
                    clauses.append(f"{_who(p.finalized_by)} finalized this {role} too")
                continue
            if p.finalized_by:
                clauses.append(f"{_who(p.finalized_by)} finalized this {role}")
            elif p.why is not None:
                clauses.append(f"the {role} {p.why.render(name)}")
        if not clauses:
            return f"fits {self.signal}" if self.signal else ""
        return "; ".join(clauses)


def _and(words: list[str]) -> str:
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"


def _who(users: tuple[str, ...]) -> str:
    if len(users) > 3:
        return f"{', '.join(users[:2])} and {len(users) - 2} others"
    return _and(list(users))


NO_EVIDENCE = "no preferences from you yet: try options, answer a quick choice or rank"
"""The reason shown when a suggestion has no explanation and the user has given no evidence."""


def why(
    explanation: Explanation | None,
    name: Callable[[BehaviorRef], str] | None = None,
    *,
    evidence: int,
) -> str:
    """The reason line of one suggestion: its explanation rendered with ``name``, or before
    any ``evidence`` (answers and rankings) and without one, :data:`NO_EVIDENCE`."""
    text = "" if explanation is None else explanation.render(name)
    if evidence == 0 and not text:
        return NO_EVIDENCE
    return text


def shared_aspects(a: Any, b: Any) -> tuple[str, ...]:
    """What behaviors ``a`` and ``b`` (library records) share: equal recipe attributes of
    the built-in library first ("motion"), then common tags ("tag bell")."""
    out: list[str] = []
    ra, rb = getattr(a, "recipe", {}) or {}, getattr(b, "recipe", {}) or {}
    if getattr(a, "source", "") == "builtin" and getattr(b, "source", "") == "builtin":
        for key, label in _ASPECTS:
            if key in ra and key in rb and ra[key] == rb[key]:
                out.append(label)
    tags_b = set(getattr(b, "tags", ()))
    out.extend(f"tag {t}" for t in getattr(a, "tags", ()) if t in tags_b and t not in _GENERIC_TAGS)
    return tuple(out)
