"""The words of the signal prior: each signal's weighted vocabulary, a behavior's words, and
a word's affinity to each signal by the text model.

The lowest part of :mod:`kuri_customizer.learning.preference.priors`, apart so that
:mod:`kuri_customizer.learning.features.shipped` (which precomputes the affinities of the built-in
words into ``shipped/signal_words.npz``) and the priors (which read that table) both import it
and not each other.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from kuri_customizer.learning.features.textmodel import text_embeddings
from kuri_customizer.names import SIGNAL_DESCRIPTIONS, SIGNALS, Signal

VOCAB_VERSION = 2
"""Bump when :data:`SIGNAL_VOCABULARY` or the scoring changes (invalidates the disk cache)."""

SIGNAL_VOCABULARY: dict[Signal, dict[str, float]] = {
    # Waiting with nothing to do: calm, steady, quiet, alive but unobtrusive — the living
    # idle of an animated character is a blink (or two) and an unhurried look around, not
    # sleep (a waiting robot is ready, so "sleepy" counts less than "calm").
    Signal.IDLE: {
        "idle": 2.0, "waiting": 1.5, "resting": 1.5, "calm": 1.5, "relaxed": 1.5, "still": 1.5,
        "quiet": 1.0, "soft": 1.0, "gentle": 1.0, "slow": 1.0, "smooth": 1.0, "sleepy": 0.5,
        "breathing": 1.0, "breathe": 1.0, "dreamy": 1.0, "peaceful": 1.0, "hum": 1.0,
        "purr": 1.0, "ambient": 1.0, "steady": 1.0, "blink": 1.5, "double-blink": 1.0,
        "neutral": 0.5, "tired": 0.5, "droopy": 0.5, "pulse": 0.5, "glow": 0.5, "fade": 0.5,
        "sway": 0.5, "float": 0.5, "heartbeat": 0.5, "alive": 0.5, "relax": 1.0, "linear": 0.5,
        "look-around": 0.5, "glance": 0.5, "down": 0.5,
    },
    # Looking for something asked for: scanning left and right (a sweep, a step-by-step tick,
    # a side-to-side shake of the head), looking down at the floor where items are, busy,
    # focused, processing.
    Signal.SEARCHING: {
        "searching": 2.0, "search": 2.0, "scan": 2.0, "scanner": 1.5, "look-around": 2.0,
        "looking": 1.5, "look": 1.0, "sweep": 1.5, "pan": 1.0, "glance": 1.0, "left": 0.5,
        "right": 0.5, "tick": 1.0, "step": 0.5, "curious": 1.0, "focused": 1.0, "busy": 1.0,
        "thinking": 1.0, "computing": 1.5, "processing": 1.0, "loading": 1.0, "sonar": 1.5,
        "radar": 1.5, "orbit": 0.5, "spin": 0.5, "rotate": 0.5, "seek": 1.5, "find": 1.0,
        "explore": 1.0, "magnifier": 1.0, "binoculars": 1.0, "dots": 0.5, "typing": 0.5,
        "whoosh": 0.5, "shake": 1.0, "down": 1.0, "snap": 0.5,
    },
    # Found the item and brings it: success, done, happy, a nod, looking up proudly, a bright
    # confirmation.
    Signal.HAS_ITEM: {
        "has_item": 2.0, "found": 2.0, "success": 1.5, "done": 1.5, "complete": 1.0,
        "delivered": 1.5, "delivery": 1.0, "happy": 1.5, "excited": 1.0, "joyful": 1.0,
        "celebrate": 1.0, "proud": 1.0, "yes": 1.5, "nod": 1.5, "agree": 1.0, "fanfare": 1.5,
        "chime": 1.0, "major": 0.5, "bright": 0.5, "bouncy": 0.5, "playful": 0.5, "smile": 1.0,
        "check": 1.0, "gift": 1.0, "box": 1.0, "package": 1.0, "bring": 1.0, "arrive": 1.0,
        "triumph": 1.0, "win": 1.0, "positive": 0.5, "cheerful": 1.0, "friendly": 0.5,
        "up": 0.5,
    },
    # Has information and needs attention: an alert, a question, a call; wide, attentive eyes,
    # looking up at you, a nod ("I have something for you").
    Signal.HAS_INFO: {
        "has_info": 2.0, "attention": 2.0, "alert": 1.5, "notice": 1.5, "notify": 1.5,
        "notification": 1.5, "message": 1.5, "information": 1.5, "info": 1.5, "question": 1.5,
        "ask": 1.0, "up": 1.0, "double-blink": 1.0, "ding-dong": 1.5, "doorbell": 1.5,
        "bell": 1.0, "beep": 1.0, "important": 1.0, "urgent": 1.0, "exclamation": 1.5,
        "warning": 1.0, "flash": 1.0, "call": 1.0, "speech": 1.0, "talk": 1.0, "mail": 1.0,
        "envelope": 1.0, "letter": 0.5, "bubble": 0.5, "lightbulb": 1.0, "idea": 1.0,
        "signal": 0.5, "hey": 1.0, "wide": 1.5, "attentive": 1.0, "nod": 1.0, "yes": 0.5,
    },
}  # fmt: skip
"""Per signal: word → weight (2 = the signal itself, 1.5 core, 1 typical, .5 associated).
Words are matched exactly against a behavior's tags and words, and by the text model."""


_STOP = frozenset(
    [
        "a",
        "an",
        "and",
        "the",
        "of",
        "on",
        "in",
        "at",
        "to",
        "its",
        "it",
        "is",
        "with",
        "then",
        "for",
        "by",
        "from",
        "as",
        "or",
        "none",
    ]
)
_WORD = re.compile(r"[a-z][a-z0-9_\-]+")


def behavior_words(name: str, tags: Sequence[str], description: str) -> list[str]:
    """A behavior's words: its tags, then the words of its name and description (deduped)."""
    out = [t.strip().lower() for t in tags if t.strip()]
    for text in (name, description):
        out.extend(w for w in _WORD.findall(text.lower()) if w not in _STOP)
    return list(dict.fromkeys(out))


def word_affinities(words: Sequence[str]) -> tuple[np.ndarray, list[list[str]]]:
    """Each word's contrastive affinity to each signal by the text model: (W, 4) and, per
    word and signal, the vocabulary word it is closest to.

    Raises:
        KuriError: the text model is not installed (says what to install).
    """
    vocab = [(s, v, w) for s in SIGNALS for v, w in SIGNAL_VOCABULARY[s].items()]
    descr = [SIGNAL_DESCRIPTIONS[s] for s in SIGNALS]
    texts = [v.replace("_", " ").replace("-", " ") for _, v, _ in vocab] + descr
    texts += [w.replace("_", " ").replace("-", " ") for w in words]
    emb = text_embeddings(texts)
    emb = emb / np.maximum(np.linalg.norm(emb, axis=1, keepdims=True), 1e-12)
    emb = np.round(emb, 4)  # the same ranking on every machine
    nv = len(vocab)
    ev, ed, ew = emb[:nv], emb[nv : nv + len(SIGNALS)], emb[nv + len(SIGNALS) :]
    sims = ew @ ev.T  # (W, V)
    aff = np.zeros((len(words), len(SIGNALS)))
    best: list[list[str]] = []
    weights = np.array([w for _, _, w in vocab]) / 2.0
    for j, s in enumerate(SIGNALS):
        cols = np.array([k for k, (t, _, _) in enumerate(vocab) if t is s])
        weighted = sims[:, cols] * weights[cols]
        k = np.argmax(weighted, axis=1)
        aff[:, j] = np.maximum(weighted[np.arange(len(words)), k], 0.5 * (ew @ ed[j]))
        best.append([vocab[int(cols[i])][1] for i in k])
    aff -= aff.mean(axis=1, keepdims=True)
    return aff, best
