"""The built-in visual library: 6,000 animated Font Awesome pictograms for Kuri's chest screen.

A recipe is a pictogram (Font Awesome Free glyph), a motion (pulse, radar sweep, bounce...),
a palette, a background style and a tempo. Which recipes exist is decided by seeded
generators over the frozen pictogram table (``behaviors/visual_pictograms.json``) and the
curated vocabulary (``behaviors/visual_vocabulary.json``), so every install has the same ids::

    from kuri_customizer.library.builtin.visual import VisualSource
    src = VisualSource()
    entry = src.entries()[42]
    data = src.load(entry.recipe, size=64, n_frames=4)   # frames (4, 64, 64, 3) uint8
"""

from __future__ import annotations

import json
from functools import cached_property

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.library.builtin.base import BuiltinEntry
from kuri_customizer.library.builtin.visual_motion import (
    MOTION_NAMES,
    MOTIONS,
    SUPERSAMPLE,
    FrameContext,
)
from kuri_customizer.library.builtin.visual_pictograms import (
    Pictogram,
    font_path,
    glyph_available,
    load_table,
    read_vocabulary,
)
from kuri_customizer.library.builtin.visual_render import (
    BACKGROUND_WORDS,
    ICON_SCALE,
    PALETTES,
    background,
    glyph_mask,
    palette,
    scheme,
    to_uint8,
)
from kuri_customizer.library.records import VisualData
from kuri_customizer.names import Modality
from kuri_customizer.resources import behaviors_dir

N_BEHAVIORS = 6000
"""Size of the built-in visual library."""
SEED = 20250213
"""Root seed of every random choice (numpy PCG64: identical on every platform)."""
TEMPOS: dict[str, tuple[int, float]] = {
    "slow": (36, 15.0),
    "medium": (30, 20.0),
    "fast": (24, 24.0),
}
"""Tempo → (frames per loop, fps): 2.4 s, 1.5 s and 1.0 s loops."""
TEMPO_WORDS = {"slow": ("slow", "relaxed"), "medium": ("steady",), "fast": ("fast", "quick")}
SIGNAL_TEMPO = {
    "idle": (0.6, 0.3, 0.1),
    "searching": (0.25, 0.5, 0.25),
    "has_item": (0.2, 0.45, 0.35),
    "has_info": (0.1, 0.4, 0.5),
}
"""Probabilities of slow/medium/fast for icons curated for a signal."""
SIGNAL_WORDS = {
    "idle": ("idle",),
    "searching": ("searching",),
    "has_item": ("has_item", "found"),
    "has_info": ("has_info", "notify"),
}
_WEIGHTS = {
    ("curated", "solid"): 9.0,
    ("curated", "regular"): 4.0,
    ("friendly", "solid"): 3.0,
    ("friendly", "regular"): 2.0,
    ("plain", "solid"): 1.0,
    ("plain", "regular"): 1.0,
}
"""Relative number of behaviors per pictogram, by (kind, style); every pictogram gets >= 1."""
TECHNICAL_CATEGORIES = frozenset(
    {"alphabet", "numbers", "mathematics", "text-formatting", "editing", "coding", "files", "money"}
    | {"punctuation-symbols", "charts-diagrams", "business", "design"}
)
"""Font Awesome categories whose icons suit a chest screen less (letters, currency, file types)."""


def _kind(pic: Pictogram) -> str:
    if pic.groups:
        return "curated"
    if not pic.categories or set(pic.categories) & TECHNICAL_CATEGORIES:
        return "plain"
    return "friendly"


MIN_SIZE, MAX_SIZE = 16, 1024
_FRAMED = ("ring", "badge")
_BG_CLASSES = {
    "dark": ("plain", "gradient", "radial"),
    "frame": ("badge", "ring", "tile"),
    "light": ("light",),
}
"""Backgrounds grouped by how they look at thumbnail scale; one pictogram cycles through them."""
_CLASS_CYCLE = np.array(["dark", "frame", "dark", "frame", "light", "dark", "frame"])
OVERRIDES_FILE = "visual_overrides.json"
"""Frozen re-draws of behaviors that came out as near-duplicates (see visual_quality.dedupe)."""


def _allocate(weights: list[float], total: int) -> list[int]:
    """Largest-remainder apportionment of ``total`` over ``weights`` (ties broken by index)."""
    w = np.asarray(weights, np.float64)
    quota = w / w.sum() * total
    if total >= len(w):  # every item gets at least one
        quota = 1.0 + w / w.sum() * (total - len(w))
    counts = np.floor(quota).astype(int)
    rest = total - int(counts.sum())
    order = sorted(range(len(w)), key=lambda i: (-(quota[i] - counts[i]), i))
    for i in order[:rest]:
        counts[i] += 1
    return [int(c) for c in counts]


class VisualSource:
    """Deterministic generator of the built-in visual behaviors (``BuiltinSource``)."""

    modality: Modality = Modality("visual")
    version: str = "visual-2"

    def __init__(self, *, n_behaviors: int = N_BEHAVIORS) -> None:
        """Args:
        n_behaviors: library size (the default is the product's; smaller for tests).
        """
        if n_behaviors < 1:
            raise KuriError(f"VisualSource: n_behaviors must be >= 1, got {n_behaviors}")
        self._n = n_behaviors
        if n_behaviors != N_BEHAVIORS:
            self.version = f"{VisualSource.version}-n{n_behaviors}"

    @cached_property
    def _vocab(self) -> dict:
        return read_vocabulary()

    def top_words(self) -> tuple[str, ...]:
        """The 40 vocabulary words the library guarantees ≥ 20 behaviors for."""
        return tuple(self._vocab["top_words"])

    def entries(self) -> list[BuiltinEntry]:
        """All entries, ordered by id (no rendering)."""
        return list(self._entries)

    @cached_property
    def _entries(self) -> tuple[BuiltinEntry, ...]:
        table = load_table()
        groups = {g["word"]: g for g in self._vocab["groups"]}
        counts = _allocate([_WEIGHTS[(_kind(p), p.style)] for p in table], self._n)
        overrides = self._overrides() if self._n == N_BEHAVIORS else {}
        entries: list[BuiltinEntry] = []
        for index, (pic, count) in enumerate(zip(table, counts, strict=True)):
            rng = np.random.default_rng([SEED, index])
            for recipe in self._recipes(pic, count, rng, groups):
                recipe.update(overrides.get(len(entries), {}))
                entries.append(self._entry(len(entries), pic, recipe, groups))
        return tuple(entries)

    def generated_recipes(self) -> list[dict]:
        """Every recipe as the seeded generator draws it, before frozen overrides."""
        table = load_table()
        counts = _allocate([_WEIGHTS[(_kind(p), p.style)] for p in table], self._n)
        groups = {g["word"]: g for g in self._vocab["groups"]}
        out: list[dict] = []
        for index, (pic, count) in enumerate(zip(table, counts, strict=True)):
            out.extend(self._recipes(pic, count, np.random.default_rng([SEED, index]), groups))
        return out

    def _overrides(self) -> dict[int, dict]:
        path = behaviors_dir() / OVERRIDES_FILE
        if not path.is_file():
            return {}
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data["version"] != VisualSource.version:
                raise KuriError(
                    f"{path}: made for {data['version']!r}, the library is {VisualSource.version!r}; "
                    "regenerate it with python -m kuri_customizer.library.builtin.visual_quality --dedupe"
                )
            out = {int(k): dict(v) for k, v in data["overrides"].items()}
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise KuriError(f"{path}: malformed overrides ({exc})") from exc
        allowed = {"motion", "background", "phase", "palette", "tempo"}
        for k, v in out.items():
            if set(v) - allowed:
                raise KuriError(
                    f"{path}: override {k} has fields {sorted(set(v) - allowed)}; allowed {sorted(allowed)}"
                )
        return out

    def _recipes(
        self, pic: Pictogram, count: int, rng: np.random.Generator, groups: dict
    ) -> list[dict]:
        signals = sorted({groups[g]["signal"] for g in pic.groups})
        preferred = [m for m in MOTION_NAMES if set(MOTIONS[m].signals) & set(signals)]
        others = [m for m in MOTION_NAMES if m not in preferred]
        motions = list(rng.permutation(preferred)) + list(rng.permutation(others))
        pals = list(rng.permutation(len(PALETTES)))
        classes = np.roll(_CLASS_CYCLE, int(rng.integers(len(_CLASS_CYCLE))))
        probs = (
            np.mean([SIGNAL_TEMPO[s] for s in signals], axis=0)
            if signals
            else (1 / 3, 1 / 3, 1 / 3)
        )
        out = []
        for j in range(count):
            tempo = ("slow", "medium", "fast")[int(rng.choice(3, p=probs))]
            motion = str(motions[j % len(motions)])
            choices = _BG_CLASSES[str(classes[j % len(classes)])]
            if MOTIONS[motion].decorated:  # rings and sweeps clash with a ring or badge
                choices = tuple(b for b in choices if b not in _FRAMED) or ("plain",)
            out.append(
                {
                    "pictogram": pic.name,
                    "style": pic.style,
                    "glyph": f"{pic.codepoint:x}",
                    "motion": motion,
                    "palette": PALETTES[int(pals[j % len(pals)])].name,
                    "background": str(choices[int(rng.integers(len(choices)))]),
                    "tempo": tempo,
                    "phase": round(float(rng.random()), 3),
                }
            )
        return out

    def _entry(self, id_: int, pic: Pictogram, recipe: dict, groups: dict) -> BuiltinEntry:
        motion = MOTIONS[recipe["motion"]]
        pal = palette(recipe["palette"])
        tags: list[str] = []

        def add(*words: str) -> None:
            for w in words:
                if w and w not in tags:
                    tags.append(w)

        for g in pic.groups:
            add(g, *groups[g]["extra"], *SIGNAL_WORDS[groups[g]["signal"]])
        add(*pic.terms)
        add(*motion.words, *motion.moods, *pal.words, *TEMPO_WORDS[recipe["tempo"]])
        add(*BACKGROUND_WORDS[recipe["background"]])
        if pic.style == "regular":
            add("outline")
        n_frames, fps = TEMPOS[recipe["tempo"]]
        label = pic.label if pic.style == "solid" else f"{pic.label} outline"
        name = f"{label} {motion.words[0]} ({pal.name})"
        mood = ", ".join(dict.fromkeys(motion.moods + pal.words[-1:]))
        article = "An" if pal.words[0][0] in "aeiou" else "A"
        desc = (
            f"{article} {pal.words[0]} {label.lower()} icon, {motion.words[0]} motion, {recipe['tempo']} tempo, "
            f"on a {recipe['background']} background; {mood}."
        )
        return BuiltinEntry(
            id=id_,
            name=name,
            tags=tuple(tags),
            description=desc,
            recipe=dict(recipe),
            duration_s=n_frames / fps,
        )

    def load(self, recipe: dict, *, size: int = 128, n_frames: int | None = None) -> VisualData:
        """Render one animation.

        Args:
            recipe: an entry's recipe.
            size: frame side in pixels (square frames).
            n_frames: render only this many frames, evenly spaced over the loop (the fps is
                scaled so the loop keeps its duration); None renders every frame.

        Returns:
            VisualData with frames of shape (T, size, size, 3), uint8 RGB.

        Raises:
            KuriError: for a malformed recipe or option.
        """
        codepoint = _validate(recipe, size)
        total, fps = TEMPOS[recipe["tempo"]]
        if n_frames is None:
            indices = np.arange(total)
        elif not isinstance(n_frames, int) or not 1 <= n_frames <= total:
            raise KuriError(
                f"visual load: n_frames must be an int in [1, {total}], got {n_frames!r}"
            )
        else:
            indices = (np.arange(n_frames) * total) // n_frames
        frames = render_frames(recipe, [int(i) for i in indices], size=size, codepoint=codepoint)
        return VisualData(frames=frames, fps=fps * len(indices) / total)

    def representative_frame(self, recipe: dict, *, size: int = 96) -> np.ndarray:
        """The one frame that shows an animation best (``poster_index``), for thumbnails.

        Returns:
            Shape (size, size, 3), uint8 RGB.

        Raises:
            KuriError: for a malformed recipe or size.
        """
        codepoint = _validate(recipe, size)
        return render_frames(recipe, [poster_index(recipe)], size=size, codepoint=codepoint)[0]


def _validate(recipe: dict, size: int) -> int:
    """Check a recipe and a size; returns the glyph's code point."""
    for key in ("style", "glyph", "motion", "palette", "background", "tempo"):
        if key not in recipe:
            raise KuriError(f"visual recipe: field {key!r} missing (got {sorted(recipe)})")
    if not isinstance(size, int) or not MIN_SIZE <= size <= MAX_SIZE:
        raise KuriError(
            f"visual load: size must be an int in [{MIN_SIZE}, {MAX_SIZE}], got {size!r}"
        )
    if recipe["motion"] not in MOTIONS:
        raise KuriError(
            f"visual recipe: motion {recipe['motion']!r} unknown; expected one of {', '.join(MOTION_NAMES)}"
        )
    if recipe["tempo"] not in TEMPOS:
        raise KuriError(
            f"visual recipe: tempo {recipe['tempo']!r} unknown; expected slow, medium or fast"
        )
    try:
        return int(str(recipe["glyph"]), 16)
    except ValueError:
        raise KuriError(
            f"visual recipe: glyph {recipe['glyph']!r} is not a hex code point"
        ) from None


def frame_count(recipe: dict) -> int:
    """Frames in one loop of the recipe's animation."""
    try:
        return TEMPOS[recipe["tempo"]][0]
    except KeyError:
        raise KuriError(
            f"visual recipe: tempo {recipe.get('tempo')!r} unknown; expected slow, medium or fast"
        ) from None


def poster_index(recipe: dict) -> int:
    """Index of the frame that shows an animation best (for thumbnails and contact sheets)."""
    total = frame_count(recipe)
    motion = MOTIONS.get(recipe.get("motion", ""))
    if motion is None:
        raise KuriError(f"visual recipe: motion {recipe.get('motion')!r} unknown")
    t = (motion.poster - float(recipe.get("phase", 0.0))) % 1.0
    return int(round(t * total)) % total


def render_frames(
    recipe: dict, indices: list[int], *, size: int, codepoint: int | None = None
) -> np.ndarray:
    """Render the frames ``indices`` (0 ≤ i < frame_count) of a validated recipe.

    Returns:
        Shape (len(indices), size, size, 3), uint8 RGB.
    """
    total = frame_count(recipe)
    motion = MOTIONS[recipe["motion"]]
    if codepoint is None:
        codepoint = int(str(recipe["glyph"]), 16)
    if not glyph_available(recipe["style"], codepoint):
        raise KuriError(
            f"visual recipe: glyph {codepoint:x} of {recipe.get('pictogram', '?')!r} is not in the installed "
            f"Font Awesome {recipe['style']} font; install fontawesomefree>=6.5,<7"
        )
    phase = float(recipe.get("phase", 0.0))
    pal = palette(recipe["palette"])
    bg_style = recipe["background"]
    base = background(bg_style, pal, size)
    icon, accent, screen = scheme(pal, bg_style)
    side = ICON_SCALE[bg_style] * size
    mask = glyph_mask(
        str(font_path(recipe["style"])), codepoint, max(8, int(round(side * SUPERSAMPLE)))
    )
    frames = np.empty((len(indices), size, size, 3), np.uint8)
    for k, i in enumerate(indices):
        ctx = FrameContext(
            size=size,
            mask=mask,
            side=side,
            icon=icon,
            accent=accent,
            screen=screen,
            canvas=base.copy(),
        )
        motion.draw(ctx, (float(i) / total + phase) % 1.0)
        frames[k] = to_uint8(ctx.canvas)
    return frames
