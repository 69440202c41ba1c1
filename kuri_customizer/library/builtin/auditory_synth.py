"""Synthesis of the auditory library: note events rendered with numpy.

A sound is a list of events (JSON-serialisable dicts); each event is one voice over a time
span: ``t`` start (s), ``d`` length (s), ``f0``→``f1`` frequency glide (Hz, exponential),
``a`` amplitude, ``env`` envelope, ``v`` voice, optional ``vib`` (vibrato depth in semitones)
and ``rate`` (Hz, for the purr's flutter). Voices: ``tone`` (oscillator in the sound's
timbre), ``bell`` (inharmonic partials), ``noise`` (band of noise centred on the glide),
``thump`` (low sine drum), ``click`` (short noise tick), ``purr`` (fluttering low rumble).
"""

from __future__ import annotations

import numpy as np

from kuri_customizer.errors import KuriError

TIMBRES: dict[str, tuple[str, ...]] = {
    "pure": ("pure", "sine", "soft"),
    "hollow": ("hollow", "square", "retro"),
    "buzzy": ("buzzy", "sawtooth", "bright"),
    "metallic": ("metallic", "fm", "shiny"),
}
"""Timbre → tag words."""
ENVELOPES = ("beep", "pluck", "swell", "perc")
VOICES = ("tone", "bell", "noise", "thump", "click", "purr")
BELL_RATIOS = {
    "pure": (1.0, 2.0, 3.0, 4.0),
    "hollow": (1.0, 3.0, 5.0, 7.0),
    "buzzy": (1.0, 2.76, 5.4, 8.93),
    "metallic": (1.0, 1.41, 2.9, 4.13),
}
"""Partial frequency ratios of the bell voice per timbre (harmonic → inharmonic)."""
NOISE_WIDTH = {"pure": 0.06, "hollow": 0.25, "buzzy": 0.7, "metallic": 0.15}
"""Half-bandwidth of the noise voice relative to its centre frequency, per timbre."""
_NYQUIST_GUARD = 9000.0
"""Harmonics above this frequency fade out (the sample rate is 22,050 Hz)."""


def _phase(freq: np.ndarray, sr: int) -> np.ndarray:
    return 2.0 * np.pi * np.cumsum(freq) / sr


def oscillator(freq: np.ndarray, timbre: str, sr: int) -> np.ndarray:
    """Band-limited oscillator following an instantaneous frequency track.

    Args:
        freq: shape (N,), Hz.
        timbre: one of ``TIMBRES``.

    Returns:
        Shape (N,), peak about 1.
    """
    ph = _phase(freq, sr)
    if timbre == "pure":
        return np.sin(ph)
    if timbre == "metallic":
        index = 1.3 * np.clip(1200.0 / np.maximum(freq, 1.0), 0.15, 1.0)
        return np.sin(ph + index * np.sin(3.5 * ph))
    if timbre not in TIMBRES:
        raise KuriError(
            f"auditory recipe: timbre {timbre!r} unknown; expected one of {', '.join(TIMBRES)}"
        )
    # sin(k ph) by the Chebyshev recurrence: one cosine instead of one sine per harmonic.
    odd_only = timbre == "hollow"
    top = 11 if odd_only else 8
    c2 = 2.0 * np.cos(ph)
    s_prev, s_k = np.zeros_like(ph), np.sin(ph)
    out = np.zeros_like(ph)
    for k in range(1, top + 1):
        if not odd_only or k % 2 == 1:
            w = np.clip((_NYQUIST_GUARD - k * freq) / 1500.0, 0.0, 1.0)
            if not w.any():
                break
            out += w * s_k / k
        s_prev, s_k = s_k, c2 * s_k - s_prev
    return out * (0.8 if timbre == "hollow" else 0.6)


def envelope(kind: str, n: int, sr: int) -> np.ndarray:
    """Amplitude envelope of ``n`` samples, shape (n,), 0 at both ends."""
    x = np.arange(n) / sr
    d = n / sr
    if kind == "beep":
        a, r = min(0.008, d / 4), min(0.025, d / 3)
        env = np.minimum(1.0, np.minimum(x / a, (d - x) / r))
    elif kind in ("pluck", "perc"):
        tau = d / (3.0 if kind == "pluck" else 5.0)
        a = 0.003 if kind == "pluck" else 0.002
        env = np.minimum(1.0, x / a) * np.exp(-np.maximum(x - a, 0.0) / tau)
        env *= np.clip((d - x) / min(0.01, d / 4), 0.0, 1.0)
    elif kind == "swell":
        env = np.sin(np.pi * np.clip(x / d, 0.0, 1.0)) ** 1.5
    else:
        raise KuriError(
            f"auditory recipe: envelope {kind!r} unknown; expected one of {', '.join(ENVELOPES)}"
        )
    return np.clip(env, 0.0, 1.0)


def _band_noise(center: np.ndarray, width: float, sr: int, rng: np.random.Generator) -> np.ndarray:
    """Noise in a band of ``2 width`` Hz around a moving centre (ring-modulated low-pass noise)."""
    from scipy.signal import butter, sosfilt

    lp = butter(4, max(20.0, width), btype="lowpass", fs=sr, output="sos")
    base = sosfilt(lp, rng.standard_normal(len(center)))
    base /= max(1e-9, float(np.std(base)))
    return base * np.cos(_phase(center, sr)) * 1.41


def render_event(ev: dict, timbre: str, sr: int, rng: np.random.Generator) -> np.ndarray:
    """One event's samples, shape (round(d * sr),)."""
    n = max(8, int(round(float(ev["d"]) * sr)))
    f0, f1 = float(ev["f0"]), float(ev.get("f1", ev["f0"]))
    x = np.arange(n) / n
    freq = f0 * (f1 / f0) ** x
    if ev.get("vib"):
        freq = freq * 2 ** (float(ev["vib"]) * np.sin(2 * np.pi * 5.5 * x * n / sr) / 12.0)
    voice = ev.get("v", "tone")
    if voice == "tone":
        y = oscillator(freq, timbre, sr)
    elif voice == "bell":
        y = np.zeros(n)
        t = np.arange(n) / sr
        for ratio, amp, decay in zip(
            BELL_RATIOS[timbre], (1.0, 0.5, 0.25, 0.12), (1.0, 1.8, 3.0, 4.5), strict=True
        ):
            if ratio * f0 < _NYQUIST_GUARD:
                y += (
                    amp
                    * np.sin(_phase(freq * ratio, sr))
                    * np.exp(-t * decay * 3.0 / max(0.05, n / sr))
                )
    elif voice == "noise":
        y = _band_noise(freq, max(40.0, NOISE_WIDTH[timbre] * min(f0, f1)), sr, rng)
        if timbre == "metallic":
            y = y + 0.5 * oscillator(freq, "metallic", sr)
    elif voice == "thump":
        y = oscillator(freq, timbre, sr) + 0.3 * np.sin(_phase(freq * 2.5, sr))
    elif voice == "click":
        y = _band_noise(freq, 0.4 * f0, sr, rng)
    elif voice == "purr":
        flutter = 0.55 + 0.45 * np.sin(2 * np.pi * float(ev.get("rate", 25.0)) * np.arange(n) / sr)
        y = (0.6 * _band_noise(freq * 2.0, 120.0, sr, rng) + oscillator(freq, timbre, sr)) * flutter
    else:
        raise KuriError(
            f"auditory recipe: voice {voice!r} unknown; expected one of {', '.join(VOICES)}"
        )
    return float(ev.get("a", 1.0)) * y * envelope(str(ev.get("env", "beep")), n, sr)


def render(events: list[dict], duration_s: float, timbre: str, sr: int, seed: int) -> np.ndarray:
    """Mix events into one waveform of ``duration_s`` seconds, shape (N,), float64."""
    rng = np.random.default_rng(seed)
    out = np.zeros(int(round(duration_s * sr)))
    for i, ev in enumerate(events):
        for key in ("t", "d", "f0"):
            if key not in ev:
                raise KuriError(f"auditory recipe: events[{i}] lacks field {key!r}")
        y = render_event(ev, timbre, sr, rng)
        start = int(round(float(ev["t"]) * sr))
        end = min(len(out), start + len(y))
        if end > start:
            out[start:end] += y[: end - start]
    return out
