"""A seeded generator of hostile media files for fuzzing the importers.

    from tests.harness.fuzz_media import generate_cases
    cases = generate_cases(tmp / "corpus", 1000, seed=0)   # tmp/corpus/<modality>/<files>

Valid files of every importable kind (GIF, MP4, WebM, PNG, JPG, WAV, MP3, OGG, FLAC, CSV, NPY)
are made with Pillow, OpenCV, soundfile and numpy, then damaged: truncated, bit-flipped,
header-swapped, emptied, mislabelled (another kind's bytes under this extension), given giant
declared sizes, or (trajectories) NaN/inf, out-of-range, wrong column counts and non-UTF-8 text.
Names are hostile too (spaces, unicode, ``..``, quotes, ``<script>``). Each case records what
the importer must do with it (``ok``: import it, ``reject``: report it, ``any``: either), and
the same ``seed`` always gives the same files, byte for byte.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.decode import EXTENSIONS
from kuri_customizer.names import Modality

KINDS = ("gif", "mp4", "webm", "png", "jpg", "wav", "mp3", "ogg", "flac", "csv", "npy")
"""The file kinds the corpus covers (also their extensions)."""
TRAJ_KINDS = ("csv", "npy")
BYTE_MUTATIONS = ("truncated", "bitflip", "header_swap", "zero_length", "mislabelled", "giant")
TRAJ_MUTATIONS = ("nan", "inf", "out_of_range", "wrong_columns", "too_short")
CSV_MUTATIONS = ("non_utf8", "utf16", "text_cells", "bad_time")
HOSTILE_NAMES = (
    "with space",
    "ünïcödé-名前",
    "a..b",
    "..dots..",
    "quote'single",
    'quote"double',
    "<script>alert(1)<\\script>",
    "<img src=x onerror=alert(1)>",
    "semi;colon,comma",
    "-leading-dash",
    "tab\tname",
    "emoji-\U0001f916",
    "back\\slash",
    "x" * 180,
)
"""Stems the generator draws from (no '/', and never a leading '.', which hides a file)."""


@dataclass(frozen=True)
class FuzzCase:
    """One generated file and what an importer must do with it."""

    path: Path
    """The file, under ``out_dir/<modality>/``."""
    kind: str
    """Its extension's kind (one of :data:`KINDS`)."""
    modality: Modality
    """The modality its extension belongs to (the folder it is in)."""
    mutation: str
    """``valid`` or the damage done (``truncated``, ``mislabelled:wav``, ``nan``...)."""
    expect: str
    """``ok`` (must import), ``reject`` (must be reported with a reason) or ``any``."""


def modality_of(kind: str) -> Modality:
    """The modality whose importer takes files with extension ``.kind``."""
    for m, exts in EXTENSIONS.items():
        if f".{kind}" in exts:
            return m
    raise ValidationError(f"kind: unknown {kind!r}; expected one of {', '.join(KINDS)}")


# ---- valid files ----------------------------------------------------------------------------
def _frames(rng: np.random.Generator, t: int = 6, size: int = 32) -> np.ndarray:
    """(T, size, size, 3) uint8: a moving square on a random background."""
    bg = rng.integers(0, 256, size=3, dtype=np.uint8)
    fg = rng.integers(0, 256, size=3, dtype=np.uint8)
    out = np.empty((t, size, size, 3), np.uint8)
    out[:] = bg
    for i in range(t):
        x = (i * 4) % (size - 8)
        out[i, 8:16, x : x + 8] = fg
    return out


def _video(frames: np.ndarray, ext: str, scratch: Path) -> bytes:
    import cv2

    fourcc = {"mp4": "mp4v", "webm": "VP80"}[ext]
    tmp = scratch / f".tmp-video.{ext}"
    h, w = frames.shape[1:3]
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter.fourcc(*fourcc), 10.0, (w, h))
    try:
        if not writer.isOpened():
            raise RuntimeError(f"OpenCV cannot write {ext} video here")
        for f in frames:
            writer.write(np.ascontiguousarray(f[..., ::-1]))
    finally:
        writer.release()
    data = tmp.read_bytes()
    tmp.unlink()
    return _fix_matroska_uids(data) if ext == "webm" else data


def _fix_matroska_uids(data: bytes) -> bytes:
    """Matroska's muxer draws random track/segment UIDs; pin them so a seed gives fixed bytes."""
    buf = bytearray(data)
    # element id, size byte (1 << 7 | length)
    for elem, size in ((b"\x73\xc5", 8), (b"\x63\xc5", 8), (b"\x73\xa4", 16)):
        start = 0
        while (i := buf.find(elem + bytes([0x80 | size]), start)) >= 0:
            j = i + len(elem) + 1
            buf[j : j + size] = b"\x11" * size
            start = j + size
    return bytes(buf)


def _ogg_crc(page: bytes) -> int:
    crc = 0
    for byte in page:
        crc ^= byte << 24
        for _ in range(8):
            crc = ((crc << 1) ^ 0x04C11DB7 if crc & 0x80000000 else crc << 1) & 0xFFFFFFFF
    return crc


def _fix_ogg_serial(data: bytes) -> bytes:
    """libvorbis/libsndfile draw a random stream serial; pin it (and redo each page's CRC)."""
    buf = bytearray(data)
    i = 0
    while buf[i : i + 4] == b"OggS" and i + 27 <= len(buf):
        nseg = buf[i + 26]
        length = 27 + nseg + sum(buf[i + 27 : i + 27 + nseg])
        buf[i + 14 : i + 18] = struct.pack("<I", 0x4B555249)
        buf[i + 22 : i + 26] = b"\0\0\0\0"
        buf[i + 22 : i + 26] = struct.pack("<I", _ogg_crc(bytes(buf[i : i + length])))
        i += length
    return bytes(buf)


def _sound(rng: np.random.Generator, fmt: str) -> bytes:
    import soundfile as sf

    sr = 8000
    t = np.arange(int(sr * 0.25)) / sr
    wave = (0.5 * np.sin(2 * np.pi * float(rng.uniform(200, 1200)) * t)).astype(np.float32)
    buf = io.BytesIO()
    subtype = {"WAV": "PCM_16", "FLAC": "PCM_16", "OGG": "VORBIS", "MP3": "MPEG_LAYER_III"}[fmt]
    sf.write(buf, wave, sr, format=fmt, subtype=subtype)
    return _fix_ogg_serial(buf.getvalue()) if fmt == "OGG" else buf.getvalue()


def _trajectory(rng: np.random.Generator, t: int = 20) -> np.ndarray:
    """(T, 3) radians inside Kuri's working range."""
    from kuri_customizer.library.records import JOINT_MAX, JOINT_MIN

    lo, hi = np.asarray(JOINT_MIN), np.asarray(JOINT_MAX)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    phase = np.linspace(0, 2 * np.pi, t)[:, None] + rng.uniform(0, np.pi, size=3)
    return mid + 0.5 * half * np.sin(phase)


def _csv_text(traj: np.ndarray, *, times: np.ndarray | None = None, header: bool = True) -> str:
    cols = ["pan", "tilt", "eyelids"]
    lines = []
    if header:
        lines.append(",".join((["time"] if times is not None else []) + cols))
    for i, row in enumerate(traj):
        cells = [repr(float(v)) for v in row]
        if times is not None:
            cells.insert(0, repr(float(times[i])))
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def valid_bytes(kind: str, rng: np.random.Generator, scratch: Path) -> bytes:
    """A small valid file of ``kind`` (random content drawn from ``rng``)."""
    import cv2
    from PIL import Image

    if kind == "gif":
        frames = _frames(rng)
        buf = io.BytesIO()
        ims = [Image.fromarray(f) for f in frames]
        ims[0].save(buf, format="GIF", save_all=True, append_images=ims[1:], duration=100)
        return buf.getvalue()
    if kind in ("mp4", "webm"):
        return _video(_frames(rng, t=8), kind, scratch)
    if kind in ("png", "jpg"):
        ok, enc = cv2.imencode(f".{kind}", _frames(rng, t=1)[0])
        if not ok:
            raise RuntimeError(f"OpenCV cannot encode {kind}")
        return enc.tobytes()
    if kind in ("wav", "mp3", "ogg", "flac"):
        return _sound(rng, kind.upper())
    traj = _trajectory(rng)
    if kind == "csv":
        if rng.random() < 0.5:
            return _csv_text(traj, times=np.arange(len(traj)) * 0.05).encode()
        return _csv_text(traj, header=bool(rng.random() < 0.5)).encode()
    if kind == "npy":
        return _npy(traj)
    raise ValidationError(f"kind: unknown {kind!r}; expected one of {', '.join(KINDS)}")


# ---- damage ---------------------------------------------------------------------------------
def _truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: int(len(data) * rng.uniform(0.02, 0.9))]


def _bitflip(data: bytes, rng: np.random.Generator) -> bytes:
    buf = bytearray(data)
    for _ in range(int(rng.integers(1, 17))):
        i = int(rng.integers(0, len(buf)))
        buf[i] ^= 1 << int(rng.integers(0, 8))
    return bytes(buf)


def _png_giant(data: bytes) -> bytes:
    """IHDR width and height set to 2^31 - 1 with a correct CRC (so only the size is wrong)."""
    buf = bytearray(data)
    ihdr = data.index(b"IHDR")
    buf[ihdr + 4 : ihdr + 12] = struct.pack(">II", 0x7FFFFFFF, 0x7FFFFFFF)
    crc = zlib.crc32(bytes(buf[ihdr : ihdr + 17])) & 0xFFFFFFFF
    buf[ihdr + 17 : ihdr + 21] = struct.pack(">I", crc)
    return bytes(buf)


def _giant(kind: str, data: bytes) -> tuple[bytes, str]:
    """(bytes, expect) with a declared size far larger than the file."""
    buf = bytearray(data)
    if kind == "png":
        return _png_giant(data), "reject"
    if kind == "npy":
        header_end = data.index(b"\n") + 1
        header = data[10:header_end].decode("latin1")
        start = header.index("(")
        end = header.index(")")
        new = header[:start] + "(1000000000000, 3)" + header[end + 1 :]
        new = new.rstrip("\n").rstrip() + " "
        pad = (64 - (10 + len(new) + 1) % 64) % 64
        new = new + " " * pad + "\n"
        head = data[:8] + struct.pack("<H", len(new)) + new.encode("latin1")
        return head + data[header_end:], "reject"
    if kind == "gif":
        buf[6:10] = struct.pack("<HH", 0xFFFF, 0xFFFF)  # logical screen size
    elif kind == "jpg":
        sof = data.find(b"\xff\xc0")
        if sof >= 0:
            buf[sof + 5 : sof + 9] = struct.pack(">HH", 0xFFFF, 0xFFFF)
    elif kind == "wav":
        buf[4:8] = struct.pack("<I", 0xFFFFFFF0)  # RIFF size
        d = data.find(b"data")
        if d >= 0:
            buf[d + 4 : d + 8] = struct.pack("<I", 0xFFFFFFF0)
    elif kind == "mp4":
        buf[0:4] = struct.pack(">I", 0xFFFFFFF0)  # first box size
    elif kind == "webm":
        buf[4:12] = b"\x01" + b"\xff" * 7  # EBML header: 8-byte size, all ones
    elif kind == "csv":
        text = data.decode()
        return (text + "1e308,1e308,1e308\n" * 3).encode(), "reject"
    else:  # mp3, ogg, flac: a huge length field in the first header
        buf[4:8] = b"\xff\xff\xff\x7f"
    return bytes(buf), "any"


def _traj_mutation(kind: str, mutation: str, rng: np.random.Generator) -> bytes:
    traj = _trajectory(rng)
    i = int(rng.integers(0, len(traj)))
    j = int(rng.integers(0, 3))
    if mutation == "nan":
        traj[i, j] = np.nan
    elif mutation == "inf":
        traj[i, j] = np.inf if rng.random() < 0.5 else -np.inf
    elif mutation == "out_of_range":
        traj[i, j] = float(rng.choice([-1.0, 1.0])) * float(rng.uniform(4.0, 1e6))
    elif mutation == "too_short":
        traj = traj[:1]
    if kind == "npy":
        if mutation == "wrong_columns":
            shapes = [(20, 2), (20, 4), (60,), (4, 5, 3)]
            shape = shapes[int(rng.integers(0, len(shapes)))]
            return _npy(rng.uniform(-0.1, 0.1, size=shape))
        return _npy(traj)
    if mutation == "wrong_columns":
        ncol = int(rng.choice([1, 2, 5, 7]))
        rows = rng.uniform(-0.1, 0.1, size=(20, ncol))
        return ("\n".join(",".join(f"{v:.4f}" for v in r) for r in rows) + "\n").encode()
    text = _csv_text(traj)
    if mutation == "non_utf8":
        return text.replace("pan", "pán").encode("latin-1") + b"\xff\xfe\x80\n"
    if mutation == "utf16":
        return text.encode("utf-16")
    if mutation == "text_cells":
        lines = text.splitlines()
        lines[1 + i % (len(lines) - 1)] = "left,<script>,'; DROP TABLE lib_behaviors;--"
        return ("\n".join(lines) + "\n").encode()
    if mutation == "bad_time":
        times = np.arange(len(traj)) * 0.05
        times[i] = times[max(i - 1, 0)] if i else -1.0
        times[-1] = times[0]
        return _csv_text(traj, times=times).encode()
    return text.encode()


def _mutations(kind: str) -> tuple[str, ...]:
    extra: tuple[str, ...] = TRAJ_MUTATIONS if kind in TRAJ_KINDS else ()
    extra += CSV_MUTATIONS if kind == "csv" else ()
    return ("valid",) * 3 + BYTE_MUTATIONS + extra


def _mislabel_expect(kind: str, other: str) -> str:
    m, o = modality_of(kind), modality_of(other)
    if m is not o:
        return "reject"
    # Same modality: decoders sniff content (a PNG named .jpg decodes), so either is fine.
    return "any"


def _stem(rng: np.random.Generator, index: int, kind: str, mutation: str) -> str:
    base = f"{index:04d}-{kind}-{mutation.replace(':', '-')}"
    if rng.random() < 0.3:
        hostile = HOSTILE_NAMES[int(rng.integers(0, len(HOSTILE_NAMES)))]
        return f"{base} {hostile}"
    return base


def generate_cases(out_dir: Path | str, n: int, *, seed: int) -> list[FuzzCase]:
    """Write ``n`` hostile files under ``out_dir/<modality>/`` and say what each one is.

    Kinds take turns (so every kind appears once ``n >= 11``); the damage and the name are drawn
    from ``np.random.default_rng(seed)``. About a quarter of the files are left valid.

    Args:
        out_dir: folder to fill (created; existing files of the same names are overwritten).
        n: number of files.
        seed: the same seed always writes the same files.

    Returns:
        One :class:`FuzzCase` per file, in generation order.
    """
    if n < 0:
        raise ValidationError(f"n: expected a count >= 0, got {n}")
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    # A few valid templates per kind, shared by the mutations (cheap, and still seeded).
    templates = {
        k: [valid_bytes(k, np.random.default_rng([seed, i, v]), root) for v in range(3)]
        for i, k in enumerate(KINDS)
    }
    cases: list[FuzzCase] = []
    for index in range(n):
        kind = KINDS[index % len(KINDS)]
        muts = _mutations(kind)
        mutation = muts[int(rng.integers(0, len(muts)))]
        data = templates[kind][int(rng.integers(0, 3))]
        expect = "any"
        if mutation == "valid":
            expect = "ok"
        elif mutation == "truncated":
            data = _truncate(data, rng)
        elif mutation == "bitflip":
            data = _bitflip(data, rng)
        elif mutation == "header_swap":
            other = KINDS[int(rng.integers(0, len(KINDS)))]
            head = templates[other][0][:16]
            data = head + data[len(head) :] if other != kind else bytes(16) + data[16:]
            mutation = f"header_swap:{other}"
        elif mutation == "zero_length":
            data, expect = b"", "reject"
        elif mutation == "mislabelled":
            other = KINDS[int(rng.integers(0, len(KINDS)))]
            while other == kind:
                other = KINDS[int(rng.integers(0, len(KINDS)))]
            data = templates[other][int(rng.integers(0, 3))]
            expect = _mislabel_expect(kind, other)
            mutation = f"mislabelled:{other}"
        elif mutation == "giant":
            data, expect = _giant(kind, data)
        else:  # trajectory / CSV content mutations
            data, expect = _traj_mutation(kind, mutation, rng), "reject"
        folder = root / modality_of(kind).value
        folder.mkdir(exist_ok=True)
        path = folder / f"{_stem(rng, index, kind, mutation)}.{kind}"
        path.write_bytes(data)
        cases.append(FuzzCase(path, kind, modality_of(kind), mutation, expect))
    return cases


def generate_corpus(out_dir: Path | str, n: int, *, seed: int) -> list[Path]:
    """Write ``n`` hostile media files under ``out_dir/<modality>/``; returns their paths.

    See :func:`generate_cases` for what each file is and what an importer must do with it.
    """
    return [c.path for c in generate_cases(out_dir, n, seed=seed)]


# ---- running a corpus through the importer --------------------------------------------------
@dataclass(frozen=True)
class FuzzOutcome:
    """What the importer did with one :class:`FuzzCase`."""

    case: FuzzCase
    """The file."""
    imported: bool
    """It became a behavior of the collection."""
    reason: str | None
    """The reason it was reported as skipped (None when imported)."""

    @property
    def hang(self) -> bool:
        """The per-file timeout stopped its decoder."""
        return self.reason is not None and "took longer than" in self.reason

    @property
    def crash(self) -> bool:
        """Its decoder process died (isolated: only this file was lost)."""
        return self.reason is not None and "decoder crashed" in self.reason

    @property
    def as_expected(self) -> bool:
        """``ok`` cases imported, ``reject`` cases reported."""
        if self.case.expect == "ok":
            return self.imported
        if self.case.expect == "reject":
            return not self.imported
        return True


def import_cases(
    lib: object, cases: list[FuzzCase], *, collection: str = "fuzz", timeout_s: float = 10.0
) -> tuple[list[FuzzOutcome], list[tuple[str, str]]]:
    """Import each modality folder of a generated corpus with the real importer.

    Args:
        lib: an open :class:`~kuri_customizer.library.Library` (writable).
        cases: from :func:`generate_cases` (one ``out_dir``).
        collection: the collection to import into.
        timeout_s: the importer's per-file timeout.

    Returns:
        (one outcome per case, in case order; the report's entries that name no corpus file,
        such as thumbnail failures of imported files).

    Raises:
        KuriError: whatever the importer raises (a fuzz run treats it as a failure).
    """
    from kuri_customizer.library.importers import import_collection, list_files

    outcomes: dict[Path, FuzzOutcome] = {}
    extra: list[tuple[str, str]] = []
    for m in Modality:
        mine = [c for c in cases if c.modality is m]
        if not mine:
            continue
        folder = mine[0].path.parent
        report = import_collection(
            lib,  # type: ignore[arg-type]
            folder,
            modality=m,
            collection=collection,
            timeout_s=timeout_s,
        )
        files, _ = list_files(folder, m)
        by_rel = {f.relative_to(folder).as_posix(): f for f in files}
        skipped: dict[Path, str] = {}
        for rel, why in report.skipped:
            if rel in by_rel:
                skipped[by_rel[rel]] = why
            else:
                extra.append((rel, why))
        imported_ids = {r.id for r in report.imported}
        for ident, f in enumerate(files):
            case = next((c for c in mine if c.path == f), None)
            if case is None:
                continue
            ok = ident in imported_ids and f not in skipped
            outcomes[f] = FuzzOutcome(case, ok, None if ok else skipped.get(f, "(not reported)"))
    return [
        outcomes.get(c.path, FuzzOutcome(c, False, "(not listed by the importer)")) for c in cases
    ], extra
