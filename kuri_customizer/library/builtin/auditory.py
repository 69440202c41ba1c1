"""The built-in auditory library: 972 synthesized sounds (27 kinds × 3 pitches × 3 tempos × 4 timbres).

Every sound is mono float32 at 22,050 Hz, 0.3–5 s, loudness-normalized to -20 LUFS-like
(peak ≤ 0.98) with raised-cosine fades at both ends::

    from kuri_customizer.library.builtin.auditory import AuditorySource
    src = AuditorySource()
    data = src.load(src.entries()[0].recipe)   # AuditoryData(waveform (N,), 22050)
"""

from __future__ import annotations

from functools import cached_property, lru_cache

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.library.builtin.auditory_dsp import SAMPLE_RATE, fade, normalize
from kuri_customizer.library.builtin.auditory_kinds import KINDS
from kuri_customizer.library.builtin.auditory_synth import TIMBRES, render
from kuri_customizer.library.builtin.base import BuiltinEntry
from kuri_customizer.library.records import AuditoryData
from kuri_customizer.names import Modality

SEED = 20250867
"""Root seed of every random choice (numpy PCG64: identical on every platform)."""
PITCHES: dict[str, tuple[float, float]] = {
    "low": (180.0, 300.0),
    "mid": (320.0, 600.0),
    "high": (650.0, 1150.0),
}
"""Pitch band → range of the base frequency, Hz."""
PITCH_WORDS = {"low": ("low", "deep"), "mid": ("mid",), "high": ("high", "bright")}
TEMPOS: dict[str, float] = {"slow": 1.5, "moderate": 1.0, "fast": 0.6}
"""Tempo → time scale of the design."""
TEMPO_WORDS = {"slow": ("slow", "relaxed"), "moderate": ("moderate",), "fast": ("fast", "quick")}
MIN_S, MAX_S = 0.3, 5.0
_URGENT = frozenset({"alarm", "beeps", "buzz", "siren", "zap", "trill"})
_CALM = frozenset({"purr", "hum", "chirp_down", "heartbeat", "tick", "chime", "whistle", "sonar"})


class AuditorySource:
    """Deterministic generator of the built-in auditory behaviors (``BuiltinSource``)."""

    modality: Modality = Modality("auditory")
    version: str = "auditory-1"

    def entries(self) -> list[BuiltinEntry]:
        """All entries, ordered by id (no synthesis)."""
        return list(self._entries)

    @cached_property
    def _entries(self) -> tuple[BuiltinEntry, ...]:
        out = []
        for k, kind_name in enumerate(KINDS):
            for p, pitch in enumerate(PITCHES):
                for t, tempo in enumerate(TEMPOS):
                    for m, timbre in enumerate(TIMBRES):
                        id_ = ((k * len(PITCHES) + p) * len(TEMPOS) + t) * len(TIMBRES) + m
                        out.append(self._entry(id_, kind_name, pitch, tempo, timbre))
        return tuple(out)

    def _entry(self, id_: int, kind_name: str, pitch: str, tempo: str, timbre: str) -> BuiltinEntry:
        rng = np.random.default_rng([SEED, id_])
        lo, hi = PITCHES[pitch]
        f0 = lo * (hi / lo) ** float(rng.random())
        kind = KINDS[kind_name]
        events = kind.design(f0, TEMPOS[tempo], rng)
        end = max(float(e["t"]) + float(e["d"]) for e in events) + 0.05
        duration = round(min(MAX_S, max(MIN_S, end)), 3)
        recipe = {
            "kind": kind_name,
            "pitch": pitch,
            "tempo": tempo,
            "timbre": timbre,
            "f0": round(f0, 2),
            "seed": int(rng.integers(2**31)),
            "duration": duration,
            "events": events,
        }
        tags: list[str] = []
        moods = list(kind.moods)
        if tempo == "fast" and kind_name in _URGENT:
            moods.append("urgent")
        if tempo == "slow" and kind_name in _CALM:
            moods.append("calm")
        for w in (
            *kind.words,
            *moods,
            *kind.signals,
            *PITCH_WORDS[pitch],
            *TEMPO_WORDS[tempo],
            *TIMBRES[timbre],
            "sound",
        ):
            if w not in tags:
                tags.append(w)
        name = f"{kind.label}, {pitch} {tempo} ({timbre})"
        mood_text = ", ".join(dict.fromkeys(moods))
        desc = f"A {tempo} {pitch}-pitched {kind.label.lower()} with a {timbre} timbre, {duration:.1f} s; {mood_text}."
        return BuiltinEntry(
            id=id_,
            name=name,
            tags=tuple(tags),
            description=desc,
            recipe=recipe,
            duration_s=duration,
        )

    def load(self, recipe: dict) -> AuditoryData:
        """Synthesize one sound.

        Returns:
            AuditoryData: waveform shape (N,), float32, N = round(duration × 22,050).

        Raises:
            KuriError: for a malformed recipe.
        """
        for key in ("timbre", "duration", "events", "seed"):
            if key not in recipe:
                raise KuriError(f"auditory recipe: field {key!r} missing (got {sorted(recipe)})")
        try:
            duration = float(recipe["duration"])
            seed = int(recipe["seed"])
        except (TypeError, ValueError):
            raise KuriError(
                "auditory recipe: duration must be a number and seed an integer"
            ) from None
        if not MIN_S <= duration <= MAX_S:
            raise KuriError(f"auditory recipe: duration {duration} s outside [{MIN_S}, {MAX_S}]")
        if not isinstance(recipe["events"], list) or not recipe["events"]:
            raise KuriError("auditory recipe: events must be a non-empty list")
        from scipy.signal import sosfilt

        y = render(recipe["events"], duration, str(recipe["timbre"]), SAMPLE_RATE, seed)
        y = sosfilt(_dc_block(), y)  # removes DC from the thumps and glides
        wave = normalize(fade(y, SAMPLE_RATE), SAMPLE_RATE)
        return AuditoryData(waveform=wave, sample_rate=SAMPLE_RATE)


@lru_cache(maxsize=1)
def _dc_block() -> np.ndarray:
    from scipy.signal import butter

    return butter(2, 25.0, btype="highpass", fs=SAMPLE_RATE, output="sos")
