"""Quality of the built-in visual and auditory libraries: counts, variety, near-duplicates, speed.

Run (full, ~2-3 min on 2 cores; writes docs/library_quality.md and docs/images/contact_sheet_visual.png)::

    .venv/bin/python benchmarks/library_quality.py

Quick look (samples 600 animations / 300 sounds for near-duplicates; writes nothing)::

    .venv/bin/python benchmarks/library_quality.py --quick
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import re
import time
from pathlib import Path

import numpy as np

from kuri_customizer.library.builtin.auditory import AuditorySource
from kuri_customizer.library.builtin.auditory_dsp import (
    SAMPLE_RATE,
    end_click,
    loudness_lufs,
    mfcc_stats,
)
from kuri_customizer.library.builtin.auditory_quality import NEAR_DUP_DIST, nearest_distances
from kuri_customizer.library.builtin.visual import (
    OVERRIDES_FILE,
    VisualSource,
    frame_count,
    poster_index,
    render_frames,
)
from kuri_customizer.library.builtin.visual_quality import (
    NEAR_DUP_BITS,
    hash_recipes,
    near_duplicates,
)
from kuri_customizer.paths import atomic_write_bytes, atomic_write_text
from kuri_customizer.resources import behaviors_dir, docs_dir

SEED = 7


def _timed(fn) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process) of one call; CPU time is what a quiet
    machine's wall time would be, the shared test machine's wall time is not."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def visual_report(quick: bool) -> dict:
    src = VisualSource()
    t = time.perf_counter()
    entries = src.entries()
    t_entries = time.perf_counter() - t
    rng = np.random.default_rng(SEED)
    tag_counts = collections.Counter(tag for e in entries for tag in set(e.tags))
    top = {w: tag_counts.get(w, 0) for w in src.top_words()}
    pictos = {(e.recipe["pictogram"], e.recipe["style"]) for e in entries}
    names = {e.recipe["pictogram"] for e in entries}
    frames = [frame_count(e.recipe) for e in entries]
    fps = [
        src.load(e.recipe, size=16, n_frames=1).fps * frame_count(e.recipe)
        for e in entries[:: max(1, len(entries) // 50)]
    ]
    sample = rng.choice(len(entries), 100, replace=False)
    src.load(entries[0].recipe)  # warm caches (fonts)
    t64 = (
        np.array(
            [_timed(lambda i=i: src.load(entries[i].recipe, size=64, n_frames=4)) for i in sample]
        )
        / 4
    )
    t128 = np.array([_timed(lambda i=i: src.load(entries[i].recipe)) for i in sample])
    pick = (
        np.arange(len(entries))
        if not quick
        else np.sort(rng.choice(len(entries), 600, replace=False))
    )
    t = time.perf_counter()
    hashes = hash_recipes([entries[i].recipe for i in pick])
    flags = near_duplicates(hashes)
    t_hash = time.perf_counter() - t
    overrides = json.loads((behaviors_dir() / OVERRIDES_FILE).read_text(encoding="utf-8"))
    raw = re.search(r"rate ([0-9.]+) ->", overrides["about"])
    return {
        "count": len(entries),
        "overrides": len(overrides["overrides"]),
        "raw_note": f"a near-duplicate rate of {100 * float(raw.group(1)):.2f} %"
        if raw
        else "a higher rate",
        "entries_s": t_entries,
        "distinct_pictograms": len(pictos),
        "distinct_icon_names": len(names),
        "motions": len({e.recipe["motion"] for e in entries}),
        "palettes": len({e.recipe["palette"] for e in entries}),
        "frames_min": min(frames),
        "frames_max": max(frames),
        "fps_min": min(fps),
        "fps_max": max(fps),
        "top_words": top,
        "near_dup_rate": float(flags.mean()),
        "near_dup_n": int(flags.sum()),
        "near_dup_of": len(pick),
        "hash_s": t_hash,
        "ms_per_64px_frame_cpu_median": 1e3 * float(np.median(t64[:, 1])),
        "ms_per_64px_frame_cpu_p95": 1e3 * float(np.percentile(t64[:, 1], 95)),
        "ms_per_64px_frame_wall_median": 1e3 * float(np.median(t64[:, 0])),
        "ms_per_128px_animation_cpu_median": 1e3 * float(np.median(t128[:, 1])),
        "ms_per_128px_animation_cpu_p95": 1e3 * float(np.percentile(t128[:, 1], 95)),
        "ms_per_128px_animation_wall_median": 1e3 * float(np.median(t128[:, 0])),
    }


def auditory_report(quick: bool) -> dict:
    src = AuditorySource()
    entries = src.entries()
    rng = np.random.default_rng(SEED)
    pick = (
        np.arange(len(entries))
        if not quick
        else np.sort(rng.choice(len(entries), 300, replace=False))
    )
    src.load(entries[0].recipe)  # warm imports
    waves, t_list = [], []
    for i in pick:
        t_list.append(_timed(lambda i=i: waves.append(src.load(entries[i].recipe).waveform)))
    times = np.array(t_list)
    durs = np.array([len(w) / SAMPLE_RATE for w in waves])
    lufs = np.array([loudness_lufs(w, SAMPLE_RATE) for w in waves])
    peaks = np.array([float(np.max(np.abs(w))) for w in waves])
    stats = np.array([mfcc_stats(w, SAMPLE_RATE) for w in waves])
    dist, _ = nearest_distances(stats)
    return {
        "count": len(entries),
        "kinds": len({e.recipe["kind"] for e in entries}),
        "measured": len(pick),
        "duration_min": float(durs.min()),
        "duration_max": float(durs.max()),
        "peak_max": float(peaks.max()),
        "lufs_min": float(lufs.min()),
        "lufs_max": float(lufs.max()),
        "lufs_std": float(lufs.std()),
        "end_clicks": int(sum(end_click(w, SAMPLE_RATE) for w in waves)),
        "dtype": str(waves[0].dtype),
        "near_dup_rate": float((dist < NEAR_DUP_DIST).mean()),
        "near_dup_n": int((dist < NEAR_DUP_DIST).sum()),
        "nn_dist_p1": float(np.percentile(dist, 1)),
        "nn_dist_median": float(np.median(dist)),
        "load_ms_cpu_median": 1e3 * float(np.median(times[:, 1])),
        "load_ms_cpu_p95": 1e3 * float(np.percentile(times[:, 1], 95)),
        "load_ms_cpu_max": 1e3 * float(np.max(times[:, 1])),
        "load_ms_wall_median": 1e3 * float(np.median(times[:, 0])),
    }


def contact_sheet(path: Path, *, n: int = 200, cols: int = 20, tile: int = 96) -> None:
    """200 random animations (seeded), each shown by its poster frame (``poster_index``)."""
    from PIL import Image

    src = VisualSource()
    entries = src.entries()
    ids = np.sort(np.random.default_rng(SEED).choice(len(entries), n, replace=False))
    rows = (n + cols - 1) // cols
    sheet = np.full((rows * (tile + 4) + 4, cols * (tile + 4) + 4, 3), 40, np.uint8)
    for k, i in enumerate(ids):
        r = entries[int(i)].recipe
        frame = render_frames(r, [poster_index(r)], size=tile)[0]
        y, x = 4 + (k // cols) * (tile + 4), 4 + (k % cols) * (tile + 4)
        sheet[y : y + tile, x : x + tile] = frame
    import io

    buf = io.BytesIO()
    Image.fromarray(sheet).save(buf, format="PNG", optimize=True)
    atomic_write_bytes(path, buf.getvalue())


def markdown(v: dict, a: dict, command: str) -> str:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    words = sorted(v["top_words"].items(), key=lambda kv: kv[1])
    word_rows = "\n".join(f"| {w} | {c} |" for w, c in words)
    return f"""# Built-in library quality

Measured by `{command}` on {platform.machine()} ({platform.python_version()}, {time.strftime("%Y-%m-%d")}).
Timings: CPU time of the measuring process per call (wall time in brackets; the 2-core
machine was shared, load average {load}); first renders include font and glyph caching.

## How the libraries are made

- **Visual** (`kuri_customizer/library/builtin/visual*.py`): a recipe is a Font Awesome Free
  pictogram (solid or outline glyph, rendered with Pillow from the installed
  `fontawesomefree` fonts), one of 31 motions (pulse, heartbeat, breathe, glow, blink, spin,
  flip, rock, swing, shake, jelly, tada, bounce, drop, float, zoom, slide, peek, fill, shine,
  orbit, ripple, radar sweep, progress ring, spinner, dot ring, typing dots, sparkle, bubbles,
  notification badge, scan line), one of 18 palettes, 7 backgrounds, 3 tempos (2.4 s at 15 fps,
  1.5 s at 20 fps, 1.0 s at 24 fps) and a loop phase. Icons named by the curated vocabulary
  (`behaviors/visual_vocabulary.json`, 30 groups aligned with idle / searching / has_item /
  has_info) get more behaviors and motions that suit their signal; every usable Font Awesome
  icon gets at least one. Tags: the group words, the icon's Font Awesome search terms, motion,
  mood, colour, tempo and background words.
- **Auditory** (`kuri_customizer/library/builtin/auditory*.py`): 27 kinds (beep, beeps, chirp
  up/down, major/minor arpeggio, motif, purr, whistle, alarm, buzz, robot babble, ding-dong,
  whoosh, trill, heartbeat, chime, pops, siren, zap, tick-tock, question, sad trombone,
  computing, hum, sonar ping, fanfare) × 3 pitch bands × 3 tempos × 4 timbres (pure sine,
  hollow square, buzzy sawtooth, metallic FM). Each recipe holds its resolved note events, so
  synthesis (band-limited oscillators, bell partials, ring-modulated noise bands, envelopes;
  numpy + scipy.signal) is a pure function of the recipe. Then a 25 Hz DC high-pass,
  raised-cosine fades (10 ms in, 30 ms out) and loudness normalization (BS.1770-like
  K-weighting and gating, soft peak limiting, peak ≤ 0.98).

## Visual ({v["count"]} animations)

| measure | value | target |
|---|---|---|
| behaviors | {v["count"]} | ≥ 5,912 |
| distinct pictograms (icon × solid/outline) | {v["distinct_pictograms"]} | ≥ 500 |
| distinct Font Awesome icons | {v["distinct_icon_names"]} | |
| motions / palettes / backgrounds | {v["motions"]} / {v["palettes"]} / 7 | |
| frames per loop | {v["frames_min"]}–{v["frames_max"]} | ≥ 12 |
| fps | {v["fps_min"]:.0f}–{v["fps_max"]:.0f} | 15–30 |
| fewest behaviors for a top-40 word | {min(v["top_words"].values())} | ≥ 20 |
| near-duplicate rate | {100 * v["near_dup_rate"]:.2f} % ({v["near_dup_n"]} of {v["near_dup_of"]}) | ≤ 1 % |
| render, 64 px, per frame (n_frames=4), CPU | {v["ms_per_64px_frame_cpu_median"]:.2f} ms median, p95 {v["ms_per_64px_frame_cpu_p95"]:.2f} (wall {v["ms_per_64px_frame_wall_median"]:.2f}) | ≤ 3 ms |
| render, full 128 px animation (24–36 frames), CPU | {v["ms_per_128px_animation_cpu_median"]:.1f} ms median, p95 {v["ms_per_128px_animation_cpu_p95"]:.1f} (wall {v["ms_per_128px_animation_wall_median"]:.1f}) | ≪ 100 ms |
| `entries()` (no rendering) | {1e3 * v["entries_s"]:.0f} ms | |

The seeded generator alone gives {v["raw_note"]}; the behaviors it made as near-duplicates were
re-drawn once (new motion, background and phase; same pictogram, palette and tempo) by
`python -m kuri_customizer.library.builtin.visual_quality --dedupe`, frozen in
`behaviors/visual_overrides.json` ({v["overrides"]} behaviors).

Near-duplicate: a behavior whose first, middle and last 128-px frames all have perceptual
hashes (`imagehash.phash`, 64 bits) within Hamming distance {NEAR_DUP_BITS} of the same frames of
another behavior. Contact sheet of 200 random animations (seed {SEED}, each at its poster
frame, `visual.poster_index`): `docs/images/contact_sheet_visual.png`.

![contact sheet](images/contact_sheet_visual.png)

Behaviors per top-40 vocabulary word (tags):

| word | behaviors |
|---|---|
{word_rows}

## Auditory ({a["count"]} sounds, {a["kinds"]} kinds; {a["measured"]} measured)

| measure | value | target |
|---|---|---|
| sounds | {a["count"]} | ≥ 867 |
| duration | {a["duration_min"]:.2f}–{a["duration_max"]:.2f} s | 0.3–5 s |
| sample format | mono {a["dtype"]}, {SAMPLE_RATE} Hz | |
| peak, max over all | {a["peak_max"]:.3f} | ≤ 0.99 |
| loudness (LUFS-like) min / max / std | {a["lufs_min"]:.2f} / {a["lufs_max"]:.2f} / {a["lufs_std"]:.3f} LU | common target −20 |
| sounds with an end click | {a["end_clicks"]} | 0 |
| near-duplicate rate | {100 * a["near_dup_rate"]:.2f} % ({a["near_dup_n"]}) | ≤ 1 % |
| nearest-neighbour MFCC distance, 1st percentile / median | {a["nn_dist_p1"]:.2f} / {a["nn_dist_median"]:.2f} | |
| synthesis per sound, CPU | {a["load_ms_cpu_median"]:.1f} ms median, p95 {a["load_ms_cpu_p95"]:.1f}, max {a["load_ms_cpu_max"]:.1f} (wall median {a["load_ms_wall_median"]:.1f}) | < 20 ms |

Near-duplicate: a sound whose MFCC statistics (means of MFCC 1–12 over each third of the
sound plus their standard deviations; 48 numbers) lie within Euclidean distance
{NEAR_DUP_DIST} of another sound's; detuning a sound by half a semitone moves it further than
that for about 90 % of the library. End click: first/last sample above 1e-3, or any sample
within 1 ms of an end above 0.03.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="sample the near-duplicate checks; write nothing"
    )
    args = parser.parse_args()
    t0 = time.perf_counter()
    v = visual_report(args.quick)
    a = auditory_report(args.quick)
    print(f"{'measure':44s} {'value':>14s}")
    for key, val in [
        *(("visual." + k, x) for k, x in v.items() if k != "top_words"),
        *(("auditory." + k, x) for k, x in a.items()),
    ]:
        print(f"{key:44s} {val:>14.4f}" if isinstance(val, float) else f"{key:44s} {val!s:>14s}")
    low = sorted(v["top_words"].items(), key=lambda kv: kv[1])[:5]
    print("fewest-tagged top words:", ", ".join(f"{w}={c}" for w, c in low))
    text = markdown(v, a, "python benchmarks/library_quality.py")
    if not args.quick:
        docs = docs_dir()
        contact_sheet(docs / "images" / "contact_sheet_visual.png")
        atomic_write_text(docs / "library_quality.md", text)
        print(
            f"wrote {docs / 'library_quality.md'} and {docs / 'images' / 'contact_sheet_visual.png'}"
        )
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
