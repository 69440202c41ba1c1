"""Quality measures of the visual library: perceptual hashes and near-duplicates.

Near-duplicate, precisely: behavior A is a near-duplicate when some other behavior B has
perceptual hashes (``imagehash.phash``, 64 bits, of the 128-px frame in grayscale) of its
first, middle and last frames each within Hamming distance ``NEAR_DUP_BITS`` (4) of A's
corresponding frame. The rate is the fraction of behaviors that are near-duplicates.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence

import numpy as np
from PIL import Image

from kuri_customizer.library.builtin.visual import (
    _FRAMED,
    OVERRIDES_FILE,
    SEED,
    VisualSource,
    frame_count,
    render_frames,
)
from kuri_customizer.library.builtin.visual_motion import MOTION_NAMES, MOTIONS
from kuri_customizer.library.builtin.visual_render import BACKGROUNDS
from kuri_customizer.paths import atomic_write_text
from kuri_customizer.resources import behaviors_dir

NEAR_DUP_BITS = 4
"""Hamming distance (of 64) at or below which two frame hashes count as the same picture."""
HASH_SIZE = 128
"""Frame side the hashes are computed at (the library's default size)."""


def phash64(frame: np.ndarray) -> int:
    """64-bit perceptual hash of one frame, shape (H, W, 3) uint8."""
    import imagehash

    bits = imagehash.phash(Image.fromarray(frame)).hash.flatten()
    return int(np.packbits(bits.astype(np.uint8)).view(">u8")[0])


def key_frame_hashes(recipe: dict, *, size: int = HASH_SIZE) -> tuple[int, int, int]:
    """Hashes of the first, middle and last frames of a recipe's animation."""
    total = frame_count(recipe)
    frames = render_frames(recipe, [0, total // 2, total - 1], size=size)
    return phash64(frames[0]), phash64(frames[1]), phash64(frames[2])


def near_duplicates(
    hashes: np.ndarray, *, max_bits: int = NEAR_DUP_BITS, block: int = 512
) -> np.ndarray:
    """Flag behaviors that have a near-duplicate elsewhere in the set.

    Args:
        hashes: shape (N, K) uint64, K frame hashes per behavior.
        max_bits: Hamming threshold per frame.
        block: rows compared at a time (memory ~ block × N × K × 8 bytes).

    Returns:
        Shape (N,) bool: True where some other row matches on all K hashes.
    """
    h = np.ascontiguousarray(hashes, dtype=np.uint64)
    n = len(h)
    flags = np.zeros(n, bool)
    for lo in range(0, n, block):
        part = h[lo : lo + block]
        dist = np.bitwise_count(part[:, None, :] ^ h[None, :, :])  # (b, N, K)
        close = (dist <= max_bits).all(axis=2)
        close[np.arange(len(part)), np.arange(lo, lo + len(part))] = False
        flags[lo : lo + len(part)] = close.any(axis=1)
    return flags


def near_duplicate_pairs(
    hashes: np.ndarray, ids: Sequence[int], *, max_bits: int = NEAR_DUP_BITS
) -> list[tuple[int, int]]:
    """The (id_a, id_b) pairs with id_a < id_b that are near-duplicates (for inspection)."""
    h = np.ascontiguousarray(hashes, dtype=np.uint64)
    out: list[tuple[int, int]] = []
    for i in range(len(h)):
        close = (np.bitwise_count(h[i + 1 :] ^ h[i]) <= max_bits).all(axis=1)
        out.extend((ids[i], ids[i + 1 + int(j)]) for j in np.flatnonzero(close))
    return out


def hash_recipes(recipes: Iterable[dict], *, size: int = HASH_SIZE) -> np.ndarray:
    """Key-frame hashes of many recipes, shape (N, 3) uint64."""
    return np.array([key_frame_hashes(r, size=size) for r in recipes], dtype=np.uint64).reshape(
        -1, 3
    )


def redraw(
    recipe: dict, rng: np.random.Generator, *, avoid: frozenset[str] | set[str] = frozenset()
) -> dict:
    """A fresh motion (not in ``avoid``), background and phase for a recipe; the pictogram,
    palette and tempo stay."""

    names = [m for m in MOTION_NAMES if m not in avoid] or list(MOTION_NAMES)
    motion = str(names[int(rng.integers(len(names)))])
    bgs = [b for b in BACKGROUNDS if not (MOTIONS[motion].decorated and b in _FRAMED)]
    return {
        "motion": motion,
        "background": str(bgs[int(rng.integers(len(bgs)))]),
        "phase": round(float(rng.random()), 3),
    }


def _clashes(pool: np.ndarray, h: np.ndarray) -> bool:
    return bool((np.bitwise_count(pool ^ h) <= NEAR_DUP_BITS).all(axis=1).any())


def dedupe(
    recipes: list[dict], hashes: np.ndarray, *, seed: int, max_tries: int = 40
) -> dict[int, dict]:
    """Re-draw behaviors until none is a near-duplicate of another.

    Walks the flagged behaviors in id order; the later of two matching behaviors is re-drawn
    (seeded by ``[seed, id, try]``) until its key frames match no other behavior.

    Args:
        recipes: every recipe, by id.
        hashes: their key-frame hashes, shape (N, 3) uint64 (updated in place).

    Returns:
        id → the recipe fields that changed.
    """
    flags = near_duplicates(hashes)
    overrides: dict[int, dict] = {}
    used: dict[tuple[str, str], set[str]] = {}
    for r in recipes:
        used.setdefault((r["pictogram"], r["style"]), set()).add(r["motion"])
    for i in (int(x) for x in np.flatnonzero(flags)):
        others = np.ones(len(hashes), bool)
        others[i] = False
        if not _clashes(hashes[others], hashes[i]):
            continue
        mine = used[(recipes[i]["pictogram"], recipes[i]["style"])]
        for k in range(max_tries):
            change = redraw(recipes[i], np.random.default_rng([seed, 7, i, k]), avoid=mine)
            h = np.array(key_frame_hashes({**recipes[i], **change}), dtype=np.uint64)
            if not _clashes(hashes[others], h):
                hashes[i] = h
                overrides[i] = change
                mine.discard(recipes[i]["motion"])
                mine.add(change["motion"])
                break
    return overrides


def write_overrides() -> None:
    """Recompute the frozen overrides file ``behaviors/visual_overrides.json``."""

    src = VisualSource()
    recipes = src.generated_recipes()
    hashes = hash_recipes(recipes)
    before = float(near_duplicates(hashes).mean())
    overrides = dedupe(recipes, hashes, seed=SEED)
    after = float(near_duplicates(hashes).mean())
    body = ",\n".join(
        f'"{k}": {json.dumps(v, sort_keys=True)}' for k, v in sorted(overrides.items())
    )
    text = (
        f'{{"version": "{VisualSource.version}", "about": "Behaviors re-drawn because they were near-duplicates '
        f'(rate {before:.4f} -> {after:.4f}); made by python -m kuri_customizer.library.builtin.visual_quality --dedupe",\n'
        f'"overrides": {{\n{body}\n}}}}\n'
    )
    atomic_write_text(behaviors_dir() / OVERRIDES_FILE, text)
    print(f"{len(overrides)} overrides; near-dup rate {before:.4f} -> {after:.4f}")


if __name__ == "__main__":  # pragma: no cover - maintenance entry point
    import sys

    if sys.argv[1:] != ["--dedupe"]:
        raise SystemExit("usage: python -m kuri_customizer.library.builtin.visual_quality --dedupe")
    write_overrides()
