"""Turning what a user types into FTS5 match expressions.

Each word becomes a group ``("word" OR "word"* OR "synonym" ...)``: the index stems with the
Porter stemmer (``searching`` finds ``search``), the prefix form finds words being typed
(``sear`` finds ``search``), and a small synonym table links the words people use for the
four signals (``look`` ~ ``glance``, ``sleepy`` ~ ``tired``, ``alarm`` ~ ``alert``...).
:func:`match_expressions` returns the strict form (all words) first, then the lenient one (any
word), so the catalog can fill a short result list with partial matches ranked after the full
ones.
"""

from __future__ import annotations

import re

_WORD_RE = re.compile(r"[^\W_]+", re.UNICODE)

# Groups of words a user may type for the same idea; every word of a group finds the others.
SYNONYM_GROUPS: tuple[tuple[str, ...], ...] = (
    ("search", "find", "seek", "look", "scan", "explore", "magnifier", "hunt"),
    ("glance", "look", "peek"),
    ("left", "west"),
    ("right", "east"),
    ("idle", "wait", "waiting", "rest", "calm", "still"),
    ("sleep", "sleepy", "tired", "drowsy", "droopy", "yawn"),
    ("happy", "joy", "glad", "smile", "cheerful", "positive"),
    ("sad", "unhappy", "sorrow", "negative"),
    ("alert", "alarm", "warning", "attention", "urgent", "siren"),
    ("info", "information", "notification", "notify", "message", "news"),
    ("item", "box", "package", "parcel", "object", "deliver", "delivery"),
    ("idea", "bulb", "lightbulb", "insight"),
    ("yes", "nod", "agree", "ok", "okay", "confirm", "check"),
    ("no", "shake", "disagree", "deny"),
    ("bouncy", "bounce", "springy", "elastic", "wobbly"),
    ("smooth", "gentle", "soft", "ease"),
    ("quick", "fast", "snappy", "rapid"),
    ("slow", "leisurely", "relaxed"),
    ("beep", "bleep", "tone", "ping"),
    ("chirp", "tweet", "bird"),
    ("up", "rise", "rising", "ascend"),
    ("down", "fall", "falling", "descend"),
    ("blink", "wink"),
    ("map", "location", "navigate", "navigation"),
    ("heart", "love"),
    ("bell", "ring", "ding", "chime"),
    ("clock", "time", "timer", "hourglass"),
    ("music", "melody", "tune", "song", "motif"),
)

_SYNONYMS: dict[str, tuple[str, ...]] = {}
for _group in SYNONYM_GROUPS:
    for _word in _group:
        _SYNONYMS[_word] = tuple(dict.fromkeys(_SYNONYMS.get(_word, ()) + _group))

MAX_WORDS = 12


def words(query: str) -> list[str]:
    """Lower-case words of ``query`` (letters and digits), at most ``MAX_WORDS``."""
    return [w.lower() for w in _WORD_RE.findall(query or "")][:MAX_WORDS]


def synonyms(word: str) -> tuple[str, ...]:
    """``word`` and the words of its synonym groups (``word`` first)."""
    return tuple(dict.fromkeys((word,) + _SYNONYMS.get(word, ())))


def _quote(word: str) -> str:
    return '"' + word.replace('"', '""') + '"'


def word_group(word: str, *, prefix: bool = True) -> str:
    """FTS5 expression matching ``word``, its prefix extensions and its synonyms."""
    terms = [_quote(word)]
    if prefix and len(word) >= 2:
        terms.append(_quote(word) + "*")
    terms += [_quote(s) for s in synonyms(word)[1:]]
    return "(" + " OR ".join(terms) + ")"


def match_expressions(query: str) -> list[str]:
    """Match expressions to try in order: every word (AND), then any word (OR).

    Returns an empty list for a query without words (the caller lists instead).
    """
    ws = list(dict.fromkeys(words(query)))
    if not ws:
        return []
    groups = [word_group(w) for w in ws]
    strict = " AND ".join(groups)
    if len(groups) == 1:
        return [strict]
    return [strict, " OR ".join(groups)]
