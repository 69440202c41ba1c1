"""A corpus of hostile bundles, each over one limit of docs/deployment.md (issue 15).

    cases = make_corpus(Path("corpus"), full=False)
    for case in cases: validate_bundle(case.path)   # each: one error naming case.expect

``full=True`` writes the sizes of the red-team report (a 1 GB WAV member, a GIF of 10,000
frames of 256 x 256, a 1 GB signals.json, a 12000 x 12000 PNG); ``full=False`` writes the
smallest sizes that break the same limit, for the test suite. The base is a valid bundle of
one signal built from small synthetic data; every case changes one thing.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.export import schema
from kuri_customizer.export.bundle import build_bundle_files, write_bundle_files
from kuri_customizer.library.records import AuditoryData, Behavior, KineticData, VisualData
from kuri_customizer.names import BehaviorRef, Modality, Signal

REFS = {
    Modality.VISUAL: BehaviorRef.parse("visual:1"),
    Modality.AUDITORY: BehaviorRef.parse("auditory:1"),
    Modality.KINETIC: BehaviorRef.parse("kinetic:1"),
}
VISUAL_DIR = "assets/visual/visual_1"
WAV = "assets/auditory/auditory_1/sound.wav"
CSV = "assets/kinetic/kinetic_1/movement.csv"


@dataclass(frozen=True)
class Case:
    """One tampered bundle."""

    name: str
    """Short name (the benchmark's row)."""
    path: Path
    """The bundle (folder or .zip)."""
    expect: str
    """Text the one-line error must contain (the file or field it names)."""


class _Synthetic:
    """The base bundle's library: one small behavior per modality."""

    version = "tampered-corpus-1"

    def get(self, ref: BehaviorRef | str) -> Behavior:
        r = BehaviorRef.parse(ref)
        return Behavior(ref=r, name=str(r), tags=("x",), description="synthetic", source="-")

    def load(self, ref: BehaviorRef | str) -> Any:
        r = BehaviorRef.parse(ref)
        rng = np.random.default_rng(0)
        if r.modality is Modality.VISUAL:
            return VisualData(frames=rng.integers(0, 256, (4, 16, 16, 3), dtype=np.uint8), fps=8.0)
        if r.modality is Modality.AUDITORY:
            t = np.arange(4000) / 16000
            return AuditoryData(np.sin(2 * np.pi * 440 * t).astype(np.float32), 16000)
        t = np.linspace(0.0, 5.0, 50)
        traj = np.stack([0.3 * np.sin(t), -0.1 * np.sin(t), 0.1 + 0 * t], axis=1)
        return KineticData(trajectory=traj, rate=49 / 5.0)


def base_files() -> dict[str, bytes]:
    """The files of the valid base bundle (signal ``idle`` has all three modalities)."""
    choices = {Signal.IDLE: dict(REFS)}
    return build_bundle_files("red-team", choices, _Synthetic(), webm=False)


def _doc(files: dict[str, bytes]) -> dict[str, Any]:
    return json.loads(files["signals.json"])


def _set_doc(files: dict[str, bytes], doc: dict[str, Any]) -> None:
    files["signals.json"] = json.dumps(doc, indent=2).encode()


def _png_header_bomb(side: int) -> bytes:
    """A real PNG of side x side black RGB pixels, compressed in chunks (never all in memory)."""
    comp = zlib.compressobj(9)
    row = b"\0" * (1 + 3 * side)
    body = bytearray()
    for _ in range(side):
        body += comp.compress(row)
    body += comp.flush()

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", side, side, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", bytes(body))
        + chunk(b"IEND", b"")
    )


def _gif(frames: int, side: int) -> bytes:
    """A GIF of ``frames`` frames on a ``side`` x ``side`` screen, each frame a 1 x 1 pixel
    change (23 bytes a frame: 10,000 frames of 256 x 256 fit in about 230 KB, as in the
    red-team report, yet decode to 2 GB of RGB)."""
    out = bytearray(b"GIF89a")
    out += struct.pack("<HHBBB", side, side, 0xF1, 0, 0)  # global table of 4 colours
    out += bytes([0, 0, 0, 255, 255, 255, 255, 0, 0, 0, 0, 255])
    out += b"\x21\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00"  # loop forever
    for i in range(frames):
        x, y = i % side, (i // side) % side
        out += b"\x21\xf9\x04\x00\x04\x00\x00\x00"  # 40 ms
        out += b"\x2c" + struct.pack("<HHHH", x, y, 1, 1) + b"\x00"
        out += b"\x02\x02\x4c\x01\x00"  # LZW (min code 2): clear, colour 1, end
    out += b"\x3b"
    return bytes(out)


def _wav_header(frames: int, rate: int) -> bytes:
    """A 16-bit mono WAV header declaring ``frames`` samples (data follows)."""
    data_len = frames * 2
    return (
        b"RIFF"
        + struct.pack("<I", 36 + data_len)
        + b"WAVEfmt "
        + struct.pack("<IHHIIHH", 16, 1, 1, rate, rate * 2, 2, 16)
        + b"data"
        + struct.pack("<I", data_len)
    )


def _zip(path: Path, files: dict[str, bytes], big: tuple[str, int] | None = None) -> Path:
    """Write ``files`` as a zip; ``big`` = (name, bytes): a member of that many zero bytes
    (after a WAV header when it is a .wav, spaces when it is .json), streamed in."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            if big is not None and name == big[0]:
                continue
            zf.writestr(name, files[name])
        if big is not None:
            name, size = big
            fill = b" " if name.endswith(".json") else b"\0"
            with zf.open(name, "w", force_zip64=True) as fh:
                written = 0
                if name.endswith(".wav"):
                    head = _wav_header((size - 44) // 2, 16000)
                    fh.write(head)
                    written = len(head)
                block = fill * (1 << 20)
                while written < size:
                    n = min(len(block), size - written)
                    fh.write(block[:n])
                    written += n
    return path


def _folder(path: Path, files: dict[str, bytes]) -> Path:
    return write_bundle_files(files, path)


def make_corpus(dest: Path, *, full: bool = False) -> list[Case]:
    """Write every tampered bundle under ``dest``; returns the cases (see the module doc)."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    cases: list[Case] = []

    def add(name: str, expect: str, build: Callable[[Path], Path]) -> None:
        cases.append(Case(name, build(dest / name), expect))

    big_wav = (1 << 30) if full else schema.MAX_MEMBER_BYTES + (1 << 20)
    add(
        "wav-member-over-64MiB",
        WAV,
        lambda p: _zip(p.with_suffix(".zip"), base_files(), (WAV, big_wav)),
    )

    def ratio(p: Path) -> Path:  # under 64 MiB, but 1000x compressed
        return _zip(p.with_suffix(".zip"), base_files(), (WAV, 16 << 20))

    add("wav-member-ratio-over-100x", WAV, ratio)
    big_json = (1 << 30) if full else 2 << 20
    add(
        "signals-json-over-1MiB-zip",
        "signals.json",
        lambda p: _zip(p.with_suffix(".zip"), base_files(), ("signals.json", big_json)),
    )

    def json_folder(p: Path) -> Path:
        files = base_files()
        files["signals.json"] = files["signals.json"] + b" " * (schema.MAX_JSON_BYTES + 1)
        return _folder(p, files)

    add("signals-json-over-1MiB-folder", "signals.json", json_folder)

    def gif_frames(p: Path) -> Path:
        files = base_files()
        files[f"{VISUAL_DIR}/animation.gif"] = (
            _gif(10_000, 256) if full else _gif(schema.MAX_FRAMES + 1, 8)
        )
        return _folder(p, files)

    add("gif-over-300-frames", "animation.gif", gif_frames)

    def repeated(p: Path) -> Path:
        files = base_files()
        doc = _doc(files)
        v = doc["signals"]["idle"]["visual"]
        v["files"]["frames"] = [v["files"]["frames"][0]] * (20_000 if full else 301)
        v["frame_count"] = len(v["files"]["frames"])
        _set_doc(files, doc)
        return _folder(p, files)

    add("frames-list-repeated", "frames", repeated)

    def repeated_short(p: Path) -> Path:  # under the count, but one file listed twice
        files = base_files()
        doc = _doc(files)
        v = doc["signals"]["idle"]["visual"]
        v["files"]["frames"] = [v["files"]["frames"][0]] * 4
        _set_doc(files, doc)
        return _folder(p, files)

    add("frames-list-duplicate", "frames", repeated_short)

    def huge_png(p: Path) -> Path:
        files = base_files()
        files[f"{VISUAL_DIR}/frame_0000.png"] = _png_header_bomb(12_000 if full else 1025)
        return _folder(p, files)

    add("png-over-1024px", "frame_0000.png", huge_png)

    def long_wav(p: Path) -> Path:
        files = base_files()
        rate = 8000
        n = int(schema.MAX_SOUND_S * rate) + rate
        files[WAV] = _wav_header(n, rate) + b"\0" * (2 * n)
        doc = _doc(files)
        doc["signals"]["idle"]["auditory"].update(sample_rate=rate, samples=n)
        _set_doc(files, doc)
        return _folder(p, files)

    add("sound-over-60s", "auditory.samples", long_wav)

    def long_wav_file_only(p: Path) -> Path:  # signals.json unchanged: the WAV header lies
        files = base_files()
        rate = 8000
        n = int(schema.MAX_SOUND_S * rate) + rate
        files[WAV] = _wav_header(n, rate) + b"\0" * (2 * n)
        return _folder(p, files)

    add("wav-file-over-60s", "sound.wav", long_wav_file_only)

    def bad_rate(p: Path) -> Path:
        files = base_files()
        files[WAV] = _wav_header(100, 100) + b"\0" * 200
        return _folder(p, files)

    add("wav-sample-rate-100Hz", "sample rate", bad_rate)

    def long_movement(p: Path) -> Path:
        files = base_files()
        t = np.linspace(0.0, schema.MAX_MOVEMENT_S + 1.0, 50)
        rows = ["time,pan,tilt,eyelids"] + [f"{x:.6f},0.0,0.0,0.1" for x in t]
        files[CSV] = ("\n".join(rows) + "\n").encode()
        return _folder(p, files)

    add("movement-over-120s", "movement.csv", long_movement)

    def fifo(p: Path) -> Path:
        out = _folder(p, base_files())
        (out / CSV).unlink()
        os.mkfifo(out / CSV)
        return out

    if hasattr(os, "mkfifo"):
        add("movement-csv-is-a-fifo", "movement.csv", fifo)

    def loop(p: Path) -> Path:
        out = _folder(p, base_files())
        (out / CSV).unlink()
        os.symlink(CSV.rsplit("/", 1)[1], out / CSV)  # movement.csv -> movement.csv
        return out

    add("movement-csv-symlink-loop", "movement.csv", loop)
    return cases


def remove_corpus(dest: Path) -> None:
    """Delete a corpus folder (FIFOs and symlinks included)."""
    shutil.rmtree(dest, ignore_errors=True)
