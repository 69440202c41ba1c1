"""The pictogram table of the built-in visual library (Font Awesome Free icons).

The table ``behaviors/visual_pictograms.json`` freezes which Font Awesome Free icons the
library uses, their code points and their search terms, so every install generates the same
behaviors even if a different ``fontawesomefree`` release is installed. Regenerate it (only
when deliberately changing the library, with a ``VisualSource.version`` bump) with::

    python -m kuri_customizer.library.builtin.visual_pictograms

Font Awesome Free: icons CC BY 4.0, fonts SIL OFL 1.1 (see docs/credits.md).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import yaml
from fontTools.ttLib import TTFont

from kuri_customizer.errors import KuriError
from kuri_customizer.paths import atomic_write_text
from kuri_customizer.resources import behaviors_dir

CREDIT = (
    "Icons: Font Awesome Free by Fonticons, Inc. (https://fontawesome.com), "
    "CC BY 4.0 (icons), SIL OFL 1.1 (fonts)"
)
"""Attribution to show wherever the visual library's icons appear (app, exported bundles)."""
TABLE_FILE = "visual_pictograms.json"
VOCABULARY_FILE = "visual_vocabulary.json"
STYLES = ("solid", "regular")
"""Font Awesome Free styles the library draws (brand logos are left out)."""
FONT_FILES = {"solid": "fa-solid-900.ttf", "regular": "fa-regular-400.ttf"}
_MAX_FIRST_VERSION = (6, 5, 0)
"""Only icons that exist since this release, the oldest ``fontawesomefree`` pyproject allows."""
_STOP = frozenset(
    {"a", "an", "and", "the", "of", "to", "for", "in", "on", "with", "or", "by", "at", "as", "is"}
    | {"it", "its", "from", "up", "off", "out", "fa", "icon", "sign", "symbol", "alt", "simple"}
    | {"solid", "regular"}
)


@dataclass(frozen=True)
class Pictogram:
    """One Font Awesome glyph the library draws."""

    name: str
    """Font Awesome icon name (``magnifying-glass``)."""
    style: str
    """``solid`` or ``regular`` (outline)."""
    codepoint: int
    """Unicode code point of the glyph in the style's font."""
    label: str
    """Human label (``Magnifying Glass``)."""
    terms: tuple[str, ...]
    """Lower-case single-word search terms from Font Awesome's metadata."""
    groups: tuple[str, ...]
    """Vocabulary groups (``search``, ``box``...) that list this icon."""
    categories: tuple[str, ...] = ()
    """Font Awesome categories (``maps``, ``emoji``...)."""

    @property
    def key(self) -> str:
        """``name/style``: unique within the table."""
        return f"{self.name}/{self.style}"


def fontawesome_dir() -> Path:
    """The ``static/fontawesomefree`` folder of the installed ``fontawesomefree`` package.

    Raises:
        KuriError: when the package is not installed.
    """
    try:
        import fontawesomefree
    except ImportError as exc:
        raise KuriError(
            "visual library: the fontawesomefree package is missing; pip install 'fontawesomefree>=6.5,<7'"
        ) from exc
    root = Path(fontawesomefree.__file__).resolve().parent / "static" / "fontawesomefree"
    if not (root / "webfonts").is_dir():
        raise KuriError(f"visual library: {root}/webfonts not found; reinstall fontawesomefree")
    return root


def font_path(style: str) -> Path:
    """Path of the TTF that holds ``style``'s glyphs."""
    if style not in FONT_FILES:
        raise KuriError(f"visual recipe: style {style!r} is not one of {', '.join(STYLES)}")
    path = fontawesome_dir() / "webfonts" / FONT_FILES[style]
    if not path.is_file():
        raise KuriError(f"visual library: font {path} not found; reinstall fontawesomefree")
    return path


@lru_cache(maxsize=4)
def _cmap(style: str) -> frozenset[int]:

    with TTFont(str(font_path(style)), lazy=True) as font:
        return frozenset(font.getBestCmap())


def glyph_available(style: str, codepoint: int) -> bool:
    """Whether the installed Font Awesome font of ``style`` maps ``codepoint`` to a glyph."""
    return codepoint in _cmap(style)


def _version_tuple(text: str) -> tuple[int, int, int]:
    nums = [int(n) for n in re.findall(r"\d+", text.split("-")[0])[:3]]
    nums += [0] * (3 - len(nums))
    return nums[0], nums[1], nums[2]


def _words(text: str) -> list[str]:
    return [w for w in re.findall(r"[a-z][a-z0-9]+", text.lower()) if w not in _STOP and len(w) > 2]


def read_vocabulary(path: Path | None = None) -> dict:
    """The curated vocabulary (``behaviors/visual_vocabulary.json``).

    Raises:
        KuriError: when the file is missing or malformed.
    """
    path = path or behaviors_dir() / VOCABULARY_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise KuriError(f"{path}: not found (the visual library's vocabulary)") from exc
    except json.JSONDecodeError as exc:
        raise KuriError(f"{path}: invalid JSON at line {exc.lineno} ({exc.msg})") from exc
    for key in ("groups", "top_words", "exclude", "exclude_categories"):
        if key not in data:
            raise KuriError(f"{path}: field {key!r} missing")
    for i, group in enumerate(data["groups"]):
        for key in ("word", "signal", "extra", "icons"):
            if key not in group:
                raise KuriError(f"{path}: groups[{i}] lacks field {key!r}")
    return data


def build_table(fa_root: Path | None = None, vocabulary: dict | None = None) -> list[dict]:
    """Build the pictogram table from the installed Font Awesome metadata.

    Returns:
        Rows sorted by (name, style): name, style, unicode (hex), label, terms, groups.
    """

    root = fa_root or fontawesome_dir()
    vocab = vocabulary or read_vocabulary()
    icons = json.loads((root / "metadata" / "icons.json").read_text(encoding="utf-8"))
    categories = yaml.safe_load((root / "metadata" / "categories.yml").read_text(encoding="utf-8"))
    excluded = set(vocab["exclude"])
    for cat in vocab["exclude_categories"]:
        excluded.update(categories.get(cat, {}).get("icons", []))
    cats_of: dict[str, list[str]] = {}
    for cat in sorted(categories):
        for icon in categories[cat].get("icons", []):
            cats_of.setdefault(icon, []).append(cat)
    groups_of: dict[str, list[str]] = {}
    for group in vocab["groups"]:
        for icon in group["icons"]:
            groups_of.setdefault(icon, []).append(group["word"])
    rows = []
    for name in sorted(icons):
        meta = icons[name]
        if name in excluded or _version_tuple(meta["changes"][0]) > _MAX_FIRST_VERSION:
            continue
        terms: list[str] = []
        for phrase in [meta.get("label", ""), *meta.get("search", {}).get("terms", [])]:
            for w in _words(str(phrase)):
                if w not in terms:
                    terms.append(w)
        for style in STYLES:
            if style in meta.get("free", []):
                rows.append(
                    {
                        "name": name,
                        "style": style,
                        "unicode": meta["unicode"],
                        "label": meta.get("label", name),
                        "terms": terms[:16],
                        "groups": groups_of.get(name, []),
                        "categories": cats_of.get(name, []),
                    }
                )
    missing = sorted(set(groups_of) - {r["name"] for r in rows} - excluded)
    if missing:
        raise KuriError(f"visual vocabulary: icons not in Font Awesome Free: {', '.join(missing)}")
    return rows


def write_table(path: Path | None = None) -> Path:
    """Regenerate ``behaviors/visual_pictograms.json``; returns its path."""
    path = path or behaviors_dir() / TABLE_FILE
    rows = build_table()
    lines = ",\n".join(json.dumps(r, sort_keys=True) for r in rows)
    text = (
        '{"about": "Font Awesome Free icons (CC BY 4.0) used by the built-in visual library; '
        'generated by kuri_customizer.library.builtin.visual_pictograms.", "pictograms": [\n'
        + lines
        + "\n]}\n"
    )
    atomic_write_text(path, text)
    return path


@lru_cache(maxsize=4)
def load_table(path: Path | None = None) -> tuple[Pictogram, ...]:
    """The frozen pictogram table, in its stored order.

    Raises:
        KuriError: when the table is missing or malformed.
    """
    path = path or behaviors_dir() / TABLE_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        rows = data["pictograms"]
        return tuple(
            Pictogram(
                name=str(r["name"]),
                style=str(r["style"]),
                codepoint=int(r["unicode"], 16),
                label=str(r["label"]),
                terms=tuple(r["terms"]),
                groups=tuple(r["groups"]),
                categories=tuple(r.get("categories", ())),
            )
            for r in rows
        )
    except FileNotFoundError as exc:
        raise KuriError(f"{path}: not found (the visual library's pictogram table)") from exc
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise KuriError(f"{path}: malformed pictogram table ({exc})") from exc


if __name__ == "__main__":  # pragma: no cover - maintenance entry point
    print(write_table())
