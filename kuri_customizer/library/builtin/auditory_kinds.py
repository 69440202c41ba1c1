"""The kinds of built-in sounds: each designs note events from a base pitch and a tempo.

``design(f0, T, rng)`` returns events (see auditory_synth) for base frequency ``f0`` Hz and
time scale ``T`` (1.5 slow, 1.0 moderate, 0.6 fast); random choices come from ``rng`` and are
resolved into the recipe, so synthesis itself is a pure function of the recipe.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Events = list[dict]


def _st(f: float, semitones: float) -> float:
    return f * 2.0 ** (semitones / 12.0)


def _ev(t: float, d: float, f0: float, f1: float | None = None, **kw: object) -> dict:
    ev: dict = {"t": round(t, 4), "d": round(d, 4), "f0": round(f0, 2)}
    if f1 is not None:
        ev["f1"] = round(f1, 2)
    ev.update(kw)
    return ev


def beep(f0: float, T: float, rng: np.random.Generator) -> Events:
    return [_ev(0.0, 0.2 * T + 0.12 + 0.1 * rng.random(), f0)]


def beeps(f0: float, T: float, rng: np.random.Generator) -> Events:
    n, step = int(rng.integers(2, 5)), float(rng.choice([0.0, 2.0, 5.0, -3.0]))
    d, gap = 0.09 * T + 0.02, 0.07 * T
    return [_ev(i * (d + gap), d, _st(f0, step * i)) for i in range(n)]


def chirp_up(f0: float, T: float, rng: np.random.Generator) -> Events:
    return [_ev(0.0, 0.25 * T + 0.12, f0, _st(f0, 7 + 10 * rng.random()), env="swell")]


def chirp_down(f0: float, T: float, rng: np.random.Generator) -> Events:
    return [_ev(0.0, 0.25 * T + 0.12, _st(f0, 7 + 10 * rng.random()), f0, env="swell")]


def _arp(f0: float, T: float, rng: np.random.Generator, steps: list[int]) -> Events:
    if rng.random() < 0.35:
        steps = steps[::-1]
    d = 0.1 * T + 0.03
    env = "pluck" if rng.random() < 0.5 else "beep"
    ev = [
        _ev(i * d, d * (2.5 if env == "pluck" else 0.95), _st(f0, s), env=env)
        for i, s in enumerate(steps)
    ]
    ev[-1]["d"] = round(ev[-1]["d"] * 2.0, 4)
    return ev


def arp_major(f0: float, T: float, rng: np.random.Generator) -> Events:
    return _arp(f0, T, rng, [0, 4, 7, 12] + ([16] if rng.random() < 0.4 else []))


def arp_minor(f0: float, T: float, rng: np.random.Generator) -> Events:
    return _arp(f0, T, rng, [0, 3, 7, 12] + ([15] if rng.random() < 0.4 else []))


def motif(f0: float, T: float, rng: np.random.Generator) -> Events:
    scale = [0, 2, 4, 7, 9, 12, 14]
    n = int(rng.integers(3, 7))
    t, out = 0.0, []
    for _ in range(n):
        d = 0.13 * T * float(rng.choice([1.0, 1.0, 0.5, 1.5]))
        out.append(_ev(t, d * 1.6, _st(f0, float(rng.choice(scale))), env="pluck"))
        t += d
    return out


def purr(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 1.2 * T + 0.5
    base = f0 / 3.0
    return [
        _ev(0.0, d, base, base * 0.9, v="purr", env="swell", rate=round(20 + 10 * rng.random(), 2))
    ]


def whistle(f0: float, T: float, rng: np.random.Generator) -> Events:
    top = _st(f0, 12 + 5 * rng.random())
    d = 0.25 * T + 0.15
    return [
        _ev(0.0, d, f0, top, env="swell", vib=0.15),
        _ev(d + 0.05, 1.5 * d, top, _st(f0, -2), env="swell", vib=0.2),
    ]


def alarm(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 0.13 * T + 0.03
    n = int(rng.integers(4, 9))
    hi = _st(f0, float(rng.choice([4, 5, 7])))
    return [_ev(i * d, d * 0.95, hi if i % 2 else f0) for i in range(n)]


def buzz(f0: float, T: float, rng: np.random.Generator) -> Events:
    n = int(rng.integers(1, 4))
    d = 0.18 * T + 0.1
    return [_ev(i * (d + 0.08 * T), d, f0 / 2.5, f0 / 2.7) for i in range(n)]


def babble(f0: float, T: float, rng: np.random.Generator) -> Events:
    t, out = 0.0, []
    for _ in range(int(rng.integers(5, 11))):
        d = (0.05 + 0.07 * rng.random()) * T + 0.02
        a, b = _st(f0, 12 * rng.uniform(-1, 1)), _st(f0, 12 * rng.uniform(-1, 1))
        out.append(_ev(t, d, a, b, env="beep"))
        t += d + 0.02 * rng.random()
    return out


def ding_dong(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 0.5 * T + 0.3
    step = float(rng.choice([4, 5, 7]))
    return [
        _ev(0.0, d, _st(f0, step), v="bell", env="perc"),
        _ev(0.35 * T + 0.1, d * 1.3, f0, v="bell", env="perc"),
    ]


def whoosh(f0: float, T: float, rng: np.random.Generator) -> Events:
    up = rng.random() < 0.5
    lo, hi = f0, _st(f0, 24)
    return [_ev(0.0, 0.5 * T + 0.25, lo if up else hi, hi if up else lo, v="noise", env="swell")]


def trill(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 0.045 * T + 0.015
    n = int((0.6 * T + 0.3) / d)
    other = _st(f0, float(rng.choice([1, 2, 3])))
    return [_ev(i * d, d, other if i % 2 else f0) for i in range(n)]


def heartbeat(f0: float, T: float, rng: np.random.Generator) -> Events:
    base = 45.0 + f0 / 12.0
    period = 0.75 * T + 0.25
    out = []
    for k in range(int(rng.integers(2, 4))):
        t = k * period
        out.append(_ev(t, 0.16, base * 1.6, base, v="thump", env="perc"))
        out.append(
            _ev(t + 0.2 * T + 0.05, 0.14, base * 1.4, base * 0.9, v="thump", env="perc", a=0.7)
        )
    return out


def chime(f0: float, T: float, rng: np.random.Generator) -> Events:
    n = int(rng.integers(1, 4))
    steps = [0, 4, 7, 12]
    return [
        _ev(i * 0.2 * T, 0.7 * T + 0.3, _st(f0, steps[i]), v="bell", env="perc") for i in range(n)
    ]


def pop(f0: float, T: float, rng: np.random.Generator) -> Events:
    n = int(rng.integers(2, 6))
    out = []
    for i in range(n):
        f = _st(f0, 6 * rng.uniform(-1, 1))
        out.append(_ev(i * (0.12 * T + 0.04), 0.06, f, f * 2.2, env="perc"))
    return out


def siren(f0: float, T: float, rng: np.random.Generator) -> Events:
    cyc = 0.4 * T + 0.15
    n = int(rng.integers(2, 4))
    hi = _st(f0, 5 + 3 * rng.random())
    out = []
    for i in range(n):
        out.append(_ev(2 * i * cyc, cyc + 0.02, f0, hi, env="swell"))
        out.append(_ev((2 * i + 1) * cyc, cyc + 0.02, hi, f0, env="swell"))
    return out


def zap(f0: float, T: float, rng: np.random.Generator) -> Events:
    n = int(rng.integers(1, 3))
    d = 0.15 * T + 0.1
    return [_ev(i * (d + 0.05), d, _st(f0, 24), f0 / 2.0, env="perc") for i in range(n)]


def tick(f0: float, T: float, rng: np.random.Generator) -> Events:
    n = int(rng.integers(4, 7))
    gap = 0.3 * T + 0.1
    out = []
    for i in range(n):
        f = f0 * (2.0 if i % 2 else 1.5)
        out.append(_ev(i * gap, 0.05, f * 2.0, v="click", env="perc", a=0.6))
        out.append(_ev(i * gap, 0.09, f, env="pluck"))
    return out


def question(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 0.15 * T + 0.08
    up = _st(f0, float(rng.choice([3, 5, 7])))
    return [_ev(0.0, d, f0), _ev(d + 0.03, 1.6 * d, f0, up, env="swell")]


def sad(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 0.22 * T + 0.08
    steps = [3, 2, 1, 0] if rng.random() < 0.5 else [7, 5, 3, 0]
    out = [_ev(i * d, d * 0.95, _st(f0, s)) for i, s in enumerate(steps)]
    out[-1].update(d=round(d * 2.2, 4), vib=0.4, env="swell")
    return out


def computing(f0: float, T: float, rng: np.random.Generator) -> Events:
    scale = [0, 3, 5, 7, 10, 12, 15]
    t, out = 0.0, []
    for _ in range(int(rng.integers(10, 20))):
        d = (0.03 + 0.03 * rng.random()) * T + 0.01
        out.append(_ev(t, d, _st(f0, float(rng.choice(scale)))))
        t += d + 0.01
    return out


def hum(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 1.6 * T + 0.6
    base = f0 / 2.0
    fifth = float(rng.choice([7, 5, 4]))
    return [
        _ev(0.0, d, base, env="swell", vib=0.05),
        _ev(0.1, d - 0.1, _st(base, fifth), env="swell", a=0.6),
    ]


def sonar(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 0.4 * T + 0.2
    echo = 0.25 * T + 0.1
    out = [_ev(0.0, d, f0, env="perc", vib=0.05)]
    for k in range(1, int(rng.integers(2, 4))):
        out.append(_ev(k * echo, d, f0, env="perc", a=0.45**k))
    return out


def fanfare(f0: float, T: float, rng: np.random.Generator) -> Events:
    d = 0.08 * T + 0.04
    steps = [0, 4, 7] if rng.random() < 0.6 else [0, 7, 12]
    out = [_ev(i * d, d, _st(f0, s)) for i, s in enumerate(steps)]
    hold = 0.3 * T + 0.25
    out += [_ev(3 * d, hold, _st(f0, s), a=0.5, env="swell") for s in (0, 4, 7, 12)]
    return out


@dataclass(frozen=True)
class Kind:
    """One kind of sound."""

    design: Callable[[float, float, np.random.Generator], Events]
    """Events from (base frequency Hz, time scale, rng)."""
    label: str
    """Display name."""
    words: tuple[str, ...]
    """Tag words."""
    moods: tuple[str, ...]
    """Mood tags (happy, calm, urgent, sad, curious...)."""
    signals: tuple[str, ...]
    """Signals it suits, added as tags."""


KINDS: dict[str, Kind] = {
    "beep": Kind(beep, "Beep", ("beep", "tone", "short"), ("neutral",), ("has_info",)),
    "beeps": Kind(beeps, "Beeps", ("beeps", "beep", "repeat"), ("attention",), ("has_info",)),
    "chirp_up": Kind(
        chirp_up, "Chirp up", ("chirp", "rising", "up"), ("curious", "happy"), ("searching",)
    ),
    "chirp_down": Kind(
        chirp_down, "Chirp down", ("chirp", "falling", "down"), ("calm",), ("idle",)
    ),
    "arp_major": Kind(
        arp_major,
        "Major arpeggio",
        ("arpeggio", "major", "melody"),
        ("happy", "success"),
        ("has_item",),
    ),
    "arp_minor": Kind(
        arp_minor,
        "Minor arpeggio",
        ("arpeggio", "minor", "melody"),
        ("sad", "thoughtful"),
        ("has_info",),
    ),
    "motif": Kind(motif, "Motif", ("motif", "melody", "tune"), ("happy", "playful"), ("has_item",)),
    "purr": Kind(purr, "Purr", ("purr", "rumble", "cat"), ("calm", "content"), ("idle",)),
    "whistle": Kind(
        whistle, "Whistle", ("whistle", "swoop"), ("playful", "curious"), ("has_info",)
    ),
    "alarm": Kind(alarm, "Alarm", ("alarm", "alert", "warning"), ("urgent",), ("has_info",)),
    "buzz": Kind(buzz, "Buzz", ("buzz", "buzzer", "error"), ("urgent", "annoyed"), ("has_info",)),
    "babble": Kind(
        babble,
        "Robot babble",
        ("babble", "robot", "talk", "chatter"),
        ("curious", "playful"),
        ("searching",),
    ),
    "ding_dong": Kind(
        ding_dong, "Ding-dong", ("ding", "dong", "doorbell", "bell"), ("friendly",), ("has_info",)
    ),
    "whoosh": Kind(
        whoosh, "Whoosh", ("whoosh", "sweep", "swish", "noise"), ("energetic",), ("searching",)
    ),
    "trill": Kind(trill, "Trill", ("trill", "warble", "bird"), ("happy", "lively"), ("has_item",)),
    "heartbeat": Kind(
        heartbeat, "Heartbeat", ("heartbeat", "thump", "pulse"), ("calm", "alive"), ("idle",)
    ),
    "chime": Kind(chime, "Chime", ("chime", "bell", "ding"), ("calm", "pleasant"), ("has_item",)),
    "pop": Kind(pop, "Pops", ("pop", "bubble", "blip"), ("playful", "happy"), ("has_item",)),
    "siren": Kind(siren, "Siren", ("siren", "wail", "alert"), ("urgent",), ("has_info",)),
    "zap": Kind(zap, "Zap", ("zap", "laser", "sci-fi"), ("energetic", "surprise"), ("has_info",)),
    "tick": Kind(
        tick, "Tick-tock", ("tick", "tock", "clock", "time"), ("calm", "patient"), ("idle",)
    ),
    "question": Kind(
        question, "Question", ("question", "rising", "hmm"), ("curious",), ("has_info",)
    ),
    "sad": Kind(
        sad, "Sad trombone", ("descending", "wah", "fail"), ("sad", "disappointed"), ("searching",)
    ),
    "computing": Kind(
        computing,
        "Computing",
        ("computing", "processing", "blips", "data"),
        ("busy", "focused"),
        ("searching",),
    ),
    "hum": Kind(hum, "Hum", ("hum", "drone", "pad"), ("calm", "sleepy"), ("idle",)),
    "sonar": Kind(
        sonar,
        "Sonar ping",
        ("sonar", "ping", "echo", "scan"),
        ("curious", "focused"),
        ("searching",),
    ),
    "fanfare": Kind(
        fanfare,
        "Fanfare",
        ("fanfare", "chord", "success", "found"),
        ("happy", "proud"),
        ("has_item",),
    ),
}
"""Kind name → Kind, in id order."""
