"""The deployment bundle: a user's finalized signals and every asset they need.

    path = export_bundle(data_dir, "alice", Path("alice-bundle"), zip=False)
    visual, auditory, kinetic = load_bundle_signal(path, "searching")

Layout (a folder, or the same tree in one ``.zip``)::

    signals.json                          versioned index (signals.schema.json)
    assets/visual/<ref>/animation.gif     looping GIF
    assets/visual/<ref>/animation.webm    when the installed OpenCV has a VP8/VP9 writer
    assets/visual/<ref>/frame_0000.png …  every frame, lossless
    assets/auditory/<ref>/sound.wav       16-bit PCM mono
    assets/kinetic/<ref>/movement.csv     time,pan,tilt,eyelids (s, rad)

``<ref>`` is the behavior reference with ``/`` and ``:`` made file-safe (``study__auditory_5``).
A bundle is assembled in a temp folder beside the target and renamed into place, so no partial
bundle ever appears at the target path.
"""

from __future__ import annotations

import datetime as _dt
import errno
import hashlib
import io
import json
import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer import paths
from kuri_customizer.errors import KuriError, NotFoundError, ValidationError
from kuri_customizer.export import media, schema
from kuri_customizer.export.schema import BUNDLE_FORMAT, SCHEMA_VERSION, read_signals_json
from kuri_customizer.library import open_library
from kuri_customizer.library.records import (
    JOINT_MAX,
    JOINT_MIN,
    JOINT_NAMES,
    JOINT_VELOCITY_LIMIT,
    AuditoryData,
    KineticData,
    VisualData,
)
from kuri_customizer.names import MODALITIES, SIGNALS, BehaviorRef, Modality, parse_signal
from kuri_customizer.store import Store

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import BehaviorReader

SIGNALS_JSON = "signals.json"


def safe_ref_name(ref: BehaviorRef) -> str:
    """A file-system-safe folder name for a ref (``study/auditory:5`` → ``study__auditory_5``)."""
    text = str(ref).replace("/", "__").replace(":", "_")
    return "".join(ch if ch.isalnum() or ch in "_.-" else "_" for ch in text)


def model_fingerprint(data_dir: Path) -> str | None:
    """SHA-256 (16 hex) over the names and contents of the trained models, None when none."""
    root = Path(data_dir) / "models"
    if not root.is_dir():
        return None
    files = sorted(p for p in root.rglob("*") if p.is_file() and not p.name.startswith("."))
    if not files:
        return None
    h = hashlib.sha256()
    for p in files:
        h.update(str(p.relative_to(root)).encode())
        with open(p, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()[:16]


def _utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _assets(ref: BehaviorRef, data: Any, *, webm: bool) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Files (relative path → bytes) and the JSON fields of one behavior's data."""
    base = f"assets/{ref.modality.value}/{safe_ref_name(ref)}"
    files: dict[str, bytes] = {}
    if ref.modality is Modality.VISUAL:
        if not isinstance(data, VisualData) or data.frames.ndim != 4 or len(data.frames) == 0:
            raise KuriError(f"{ref}: the library returned no animation frames")
        entry: dict[str, Any] = {
            "fps": float(data.fps),
            "frame_count": int(len(data.frames)),
            "height": int(data.frames.shape[1]),
            "width": int(data.frames.shape[2]),
        }
        gif = f"{base}/animation.gif"
        files[gif] = media.gif_bytes(data)
        frame_names = []
        for i, frame in enumerate(data.frames):
            name = f"{base}/frame_{i:04d}.png"
            files[name] = media.png_bytes(frame)
            frame_names.append(name)
        names: dict[str, Any] = {"gif": gif, "frames": frame_names}
        if webm:
            blob = media.webm_bytes(data)
            if blob:
                names["webm"] = f"{base}/animation.webm"
                files[f"{base}/animation.webm"] = blob
        entry["files"] = names
        entry["duration_s"] = float(data.duration_s)
    elif ref.modality is Modality.AUDITORY:
        if not isinstance(data, AuditoryData) or len(data.waveform) == 0:
            raise KuriError(f"{ref}: the library returned no sound")
        wav = f"{base}/sound.wav"
        files[wav] = media.wav_bytes(data)
        entry = {
            "sample_rate": int(data.sample_rate),
            "samples": int(len(data.waveform)),
            "duration_s": float(data.duration_s),
            "files": {"wav": wav},
        }
    else:
        if not isinstance(data, KineticData) or len(data.trajectory) < 2:
            raise KuriError(f"{ref}: the library returned no movement")
        path = f"{base}/movement.csv"
        files[path] = media.kinetic_csv(data).encode()
        entry = {
            "samples": int(len(data.trajectory)),
            "duration_s": float(data.duration_s),
            "files": {"csv": path},
        }
    return entry, files


def build_bundle_files(
    user: str,
    choices: dict,
    library: BehaviorReader,
    *,
    model_fp: str | None = None,
    webm: bool = True,
) -> dict[str, bytes]:
    """Every file of a bundle (relative path → bytes) for ``choices`` (as
    ``Store.final_signals``); signals or modalities that are absent become null.

    Raises:
        NotFoundError: a chosen behavior is not in the library.
    """
    files: dict[str, bytes] = {}
    signals: dict[str, dict[str, Any]] = {}
    done: dict[BehaviorRef, dict[str, Any]] = {}
    for signal in SIGNALS:
        per = choices.get(signal, {})
        signals[signal.value] = {}
        for modality in MODALITIES:
            ref = per.get(modality)
            if ref is None:
                signals[signal.value][modality.value] = None
                continue
            ref = BehaviorRef.parse(ref)
            if ref not in done:
                try:
                    behavior = library.get(ref)
                    data = library.load(ref)
                except NotFoundError:
                    raise
                except KuriError as exc:
                    raise KuriError(f"{signal.value}.{modality.value} ({ref}): {exc}") from exc
                entry, blobs = _assets(ref, data, webm=webm)
                files.update(blobs)
                done[ref] = {
                    "ref": str(ref),
                    "name": behavior.label,
                    **({"study_name": behavior.study_name} if behavior.study_name else {}),
                    "tags": list(behavior.tags),
                    "description": behavior.description,
                    **entry,
                }
            signals[signal.value][modality.value] = done[ref]
    doc = {
        "format": BUNDLE_FORMAT,
        "schema_version": SCHEMA_VERSION,
        "user": user,
        "created": _utc_now(),
        "generator": "kuri-customizer",
        "library_version": library.version,
        "model_fingerprint": model_fp,
        "joints": {
            "names": list(JOINT_NAMES),
            "min": [float(x) for x in JOINT_MIN],
            "max": [float(x) for x in JOINT_MAX],
            "velocity_limit": [float(x) for x in JOINT_VELOCITY_LIMIT],
        },
        "signals": signals,
    }
    files[SIGNALS_JSON] = (json.dumps(doc, indent=2) + "\n").encode()
    return files


def write_bundle_files(files: dict[str, bytes], out_path: Path, *, zip: bool = False) -> Path:
    """Write ``files`` as a folder (or a ``.zip``) at ``out_path`` atomically.

    The tree is built in a hidden temp folder beside the target, fsynced and renamed; an
    existing bundle at the target is replaced only once the new one is complete.

    Raises:
        KuriError: when the target's folder cannot be written, or the target is something
            other than a bundle (a non-empty folder without signals.json, or a plain file
            where a folder goes).
    """
    out_path = Path(out_path)
    parent = out_path.parent.resolve()
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KuriError(f"{out_path}: cannot create its folder ({exc.strerror})") from exc
    if zip:
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name in sorted(files):
                zf.writestr(name, files[name])
        if out_path.is_dir():
            raise KuriError(f"{out_path}: is a folder; give a .zip file path")
        try:
            paths.atomic_write_bytes(out_path, buf.getvalue())
        except OSError as exc:
            raise KuriError(f"{out_path}: cannot write it ({exc.strerror})") from exc
        return out_path
    if out_path.exists():
        if not out_path.is_dir():
            raise KuriError(f"{out_path}: exists and is not a folder")
        if any(out_path.iterdir()) and not (out_path / SIGNALS_JSON).is_file():
            raise KuriError(f"{out_path}: a non-empty folder that is not a bundle; not replacing")
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_path.name}.", suffix=".tmp", dir=parent))
        # mkdtemp makes it 0700; a bundle folder gets what mkdir would give (the umask's).
        os.chmod(tmp, 0o777 & ~paths.current_umask())
    except OSError as exc:
        raise KuriError(f"{out_path}: cannot write beside it ({exc.strerror})") from exc
    try:
        for name, blob in files.items():
            target = tmp / name
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(target, "wb") as fh:
                fh.write(blob)
                fh.flush()
                os.fsync(fh.fileno())
        old = None
        if out_path.exists():
            old = parent / f".{out_path.name}.old-{os.getpid()}"
            os.replace(out_path, old)
        os.replace(tmp, out_path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        _fsync_dir(parent)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise KuriError(f"{out_path}: cannot write the bundle ({exc.strerror or exc})") from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_path


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def export_bundle(
    data_dir: Path,
    user: str,
    out_path: Path,
    *,
    zip: bool = False,
    library: BehaviorReader | None = None,
    webm: bool = True,
) -> Path:
    """Write the bundle of ``user``'s finalized signals to ``out_path``; returns it.

    Args:
        data_dir: the data directory holding the store and the library.
        user: an existing user's name.
        out_path: the bundle folder (or ``.zip`` file when ``zip``).
        zip: write one ``.zip`` instead of a folder.
        library: an open library (default: ``open_library(data_dir)``).
        webm: also write WebM when the installed OpenCV can.

    Raises:
        NotFoundError: unknown user, or a chosen behavior missing from the library.
        KuriError: when the target cannot be written.
    """

    with Store.open(data_dir) as store:
        name = store.user(user, create=False).name
        choices = store.final_signals(name)
    if library is not None:
        files = build_bundle_files(
            name, choices, library, model_fp=model_fingerprint(Path(data_dir)), webm=webm
        )
    else:
        own = open_library(data_dir, build=True, progress=False)
        try:
            files = build_bundle_files(
                name, choices, own, model_fp=model_fingerprint(Path(data_dir)), webm=webm
            )
        finally:
            own.close()
    written = write_bundle_files(files, out_path, zip=zip)
    _record_owner(Path(data_dir), name, written)
    return written


def _record_owner(data_dir: Path, user: str, path: Path) -> None:
    """Record a bundle written inside the data directory as ``user``'s (for ``user delete``)."""

    try:
        rel = Path(path).resolve().relative_to(Path(data_dir).resolve())
    except ValueError:
        return  # outside the data directory: the user's own file, never deleted by us
    with Store.open(data_dir) as store:
        store.record_file(user, rel.as_posix(), kind="export")


# -- reading ---------------------------------------------------------------------------------


def _size_text(n: int) -> str:
    return f"{n:,} bytes"


class BundleReader:
    """Read-only access to a bundle's files, whether a folder, a ``.zip`` or a signals.json.

    Every read checks the limits of docs/deployment.md before any byte is decompressed or
    decoded: a zip member's declared size (and ratio to its compressed size), a file's size on
    disk, and that a file in a folder is a regular file (a FIFO or device is never opened for
    reading, a symlink loop is refused by name).
    """

    def __init__(self, path: Path) -> None:
        """Open ``path``.

        Raises:
            NotFoundError: nothing at ``path``. ValidationError: not a bundle, or a zip with
                more than ``MAX_ZIP_MEMBERS`` entries.
        """
        self.path = Path(path)
        self._zip: zipfile.ZipFile | None = None
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            raise NotFoundError(
                f"{self.path}: no bundle here (expected a folder, .zip or json)"
            ) from None
        except OSError as exc:  # a symlink loop (ELOOP), a path through a file ...
            raise ValidationError(f"{self.path}: cannot open it ({exc.strerror})") from None
        if stat.S_ISDIR(st.st_mode):
            self.root: Path | None = self.path
        elif not stat.S_ISREG(st.st_mode):
            raise ValidationError(
                f"{self.path}: not a regular file or folder; expected a folder, .zip or json"
            )
        elif zipfile.is_zipfile(self.path):
            try:
                self._zip = zipfile.ZipFile(self.path)
            except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
                raise ValidationError(f"{self.path}: not a readable zip ({exc})") from None
            if len(self._zip.infolist()) > schema.MAX_ZIP_MEMBERS:
                n = len(self._zip.infolist())
                self._zip.close()
                raise ValidationError(
                    f"{self.path}: {n} entries; a bundle may hold at most {schema.MAX_ZIP_MEMBERS}"
                )
            self.root = None
        else:
            self.root = self.path.parent

    @property
    def json_name(self) -> str:
        """The index file's name inside the bundle."""
        if self._zip is None and self.path.is_file():
            return self.path.name
        return SIGNALS_JSON

    def exists(self, name: str) -> bool:
        """Whether relative file ``name`` is in the bundle (and stays inside it)."""
        try:
            self.read(name)
        except (NotFoundError, ValidationError):
            return False
        return True

    def limit(self, name: str) -> int:
        """The most bytes file ``name`` may hold (signals.json 1 MiB, a CSV 8 MiB, else 64 MiB)."""
        if name == self.json_name:
            return schema.MAX_JSON_BYTES
        if name.lower().endswith(".csv"):
            return schema.MAX_CSV_BYTES
        return schema.MAX_MEMBER_BYTES

    def read(self, name: str) -> bytes:
        """The bytes of relative file ``name``.

        Raises:
            NotFoundError: missing. ValidationError: a path leaving the bundle, a file over its
                size limit (declared or on disk), a zip member compressed suspiciously well, or
                something other than a regular file.
        """
        parts = Path(name).parts
        if not name or Path(name).is_absolute() or ".." in parts:
            raise ValidationError(f"{name!r}: file paths must be relative and stay in the bundle")
        limit = self.limit(name)
        if self._zip is not None:
            try:
                info = self._zip.getinfo(name)
            except KeyError:
                raise NotFoundError(f"{name}: missing from {self.path}") from None
            if info.file_size > limit:
                raise ValidationError(
                    f"{name}: {_size_text(info.file_size)} uncompressed; the limit is "
                    f"{_size_text(limit)}"
                )
            if (
                info.file_size > schema.ZIP_RATIO_FREE_BYTES
                and info.file_size > schema.MAX_ZIP_RATIO * max(1, info.compress_size)
            ):
                raise ValidationError(
                    f"{name}: {_size_text(info.file_size)} compressed into "
                    f"{info.compress_size} bytes; a member may expand at most "
                    f"{schema.MAX_ZIP_RATIO}x (a zip bomb?)"
                )
            try:
                with self._zip.open(info) as fh:
                    data = fh.read(limit + 1)
            except (zipfile.BadZipFile, OSError, EOFError, ValueError, RuntimeError) as exc:
                raise ValidationError(f"{name}: unreadable in {self.path} ({exc})") from None
            if len(data) > limit:  # pragma: no cover - zipfile stops at the declared size
                raise ValidationError(f"{name}: larger than its limit of {_size_text(limit)}")
            return data
        assert self.root is not None
        try:
            target = (self.root / name).resolve(strict=False)
        except (RuntimeError, OSError):  # Python < 3.13 raises RuntimeError on a loop
            raise ValidationError(f"{name}: a symlink loop; expected a file") from None
        if self.root.resolve() not in target.parents:
            raise ValidationError(f"{name!r}: file paths must stay in the bundle")
        try:
            st = os.stat(target)
        except FileNotFoundError:
            raise NotFoundError(f"{name}: missing from {self.path}") from None
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise ValidationError(f"{name}: a symlink loop; expected a file") from None
            raise ValidationError(f"{name}: unreadable ({exc.strerror})") from None
        if stat.S_ISDIR(st.st_mode):
            raise ValidationError(f"{name}: is a folder, expected a file")
        if not stat.S_ISREG(st.st_mode):
            raise ValidationError(f"{name}: not a regular file (a FIFO, socket or device)")
        if st.st_size > limit:
            raise ValidationError(
                f"{name}: {_size_text(st.st_size)}; the limit is {_size_text(limit)}"
            )
        try:
            # O_NONBLOCK: should the file be swapped for a FIFO after the check, open returns
            # at once instead of waiting for a writer; fstat then refuses it.
            fd = os.open(target, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        except OSError as exc:
            raise ValidationError(f"{name}: unreadable ({exc.strerror})") from None
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise ValidationError(f"{name}: not a regular file (a FIFO, socket or device)")
            with os.fdopen(fd, "rb", closefd=False) as fh:
                data = fh.read(limit + 1)
        except OSError as exc:
            raise ValidationError(f"{name}: unreadable ({exc.strerror})") from None
        finally:
            os.close(fd)
        if len(data) > limit:
            raise ValidationError(f"{name}: larger than its limit of {_size_text(limit)}")
        return data

    def close(self) -> None:
        """Close the zip, if any."""
        if self._zip is not None:
            self._zip.close()

    def __enter__(self) -> BundleReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def load_bundle_signal(
    path: Path | str, signal: str
) -> tuple[VisualData | None, AuditoryData | None, KineticData | None]:
    """The three behaviors of ``signal`` from a bundle (folder, .zip or signals.json).

    Visual frames come from the lossless PNGs; a modality left out is None.

    Raises:
        NotFoundError: no bundle at ``path`` or a file it names is missing.
        ValidationError: the bundle or one of its files is malformed.
    """
    sig = parse_signal(signal)
    with BundleReader(Path(path)) as reader:
        doc = read_signals_json(reader.read(reader.json_name), where=reader.json_name)
        entry = doc["signals"][sig.value]
        visual = auditory = kinetic = None
        if entry["visual"] is not None:
            v = entry["visual"]

            names = v["files"]["frames"]
            stack: np.ndarray | None = None
            for i, n in enumerate(names):  # the schema capped the count; the size is checked
                frame = media.read_png(reader.read(n), where=n)  # before each decode
                if frame.shape[:2] != (v["height"], v["width"]):
                    raise ValidationError(
                        f"{n}: {frame.shape[1]}x{frame.shape[0]} pixels; signals.json says "
                        f"{v['width']}x{v['height']}"
                    )
                if stack is None:
                    stack = np.empty((len(names), *frame.shape), dtype=np.uint8)
                stack[i] = frame
            assert stack is not None
            visual = VisualData(frames=stack, fps=float(v["fps"]))
        if entry["auditory"] is not None:
            a = entry["auditory"]
            name = a["files"]["wav"]
            auditory = media.read_wav(reader.read(name), where=name, expected_samples=a["samples"])
        if entry["kinetic"] is not None:
            name = entry["kinetic"]["files"]["csv"]
            kinetic = media.read_kinetic_csv(reader.read(name), where=name)
    return visual, auditory, kinetic


def bundle_gif(path: Path | str, signal: str) -> bytes | None:
    """The GIF bytes of ``signal``'s animation in a bundle, None when it has no visual."""
    sig = parse_signal(signal)
    with BundleReader(Path(path)) as reader:
        doc = read_signals_json(reader.read(reader.json_name), where=reader.json_name)
        visual = doc["signals"][sig.value]["visual"]
        return None if visual is None else reader.read(visual["files"]["gif"])
