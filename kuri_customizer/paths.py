"""Where user data lives: platformdirs' user data directory, ``KURI_CUSTOMIZER_HOME``, or
``--data-dir``, in that order of increasing precedence.

Layout under the data directory::

    kuri.sqlite3        the catalog and every user event (kuri_customizer.store)
    cache/              generated behavior data and thumbnails (kuri_customizer.library)
    models/             trained feature and reward models (kuri_customizer.learning)
    exports/            default place for bundles
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path

from kuri_customizer.errors import KuriError

ENV_HOME = "KURI_CUSTOMIZER_HOME"
APP_NAME = "kuri-customizer"


def data_dir(override: str | os.PathLike[str] | None = None, *, create: bool = True) -> Path:
    """Return the data directory, creating it when ``create``.

    Raises:
        KuriError: when the directory cannot be created or written.
    """
    if override is not None and str(override) != "":
        path = Path(override).expanduser()
    elif os.environ.get(ENV_HOME):
        path = Path(os.environ[ENV_HOME]).expanduser()
    else:
        import platformdirs

        path = Path(platformdirs.user_data_dir(APP_NAME, appauthor=False))
    if create:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise KuriError(f"data directory {path}: cannot create it ({exc.strerror})") from exc
        if not os.access(path, os.W_OK):
            raise KuriError(
                f"data directory {path}: not writable; pass --data-dir or set {ENV_HOME}"
            )
    return path.resolve()


def database_path(root: Path) -> Path:
    """The SQLite database inside a data directory."""
    return root / "kuri.sqlite3"


def cache_dir(root: Path) -> Path:
    """Generated assets (behavior data, thumbnails)."""
    path = root / "cache"
    path.mkdir(parents=True, exist_ok=True)
    return path


def models_dir(root: Path) -> Path:
    """Trained models."""
    path = root / "models"
    path.mkdir(parents=True, exist_ok=True)
    return path


_KEEP = frozenset("abcdefghijklmnopqrstuvwxyz0123456789-")
MAX_USER_KEY = 96
"""Longest :func:`user_file_key` spelled out; longer ones become a digest."""


def user_file_key(name: str) -> str:
    """An injective, file-system-safe spelling of a user name for per-user files and folders.

    Lower-case ASCII letters, digits and ``-`` stay as they are; every other character
    (upper case, ``_``, ``.``, ``/``, non-ASCII ...) becomes ``_`` followed by the two-digit
    hex of each of its UTF-8 bytes (``a/b`` → ``a_2fb``, ``a_b`` → ``a_5fb``, ``A`` → ``_41``).
    Distinct names therefore never share a file name, also on case-insensitive file systems.
    An encoding longer than :data:`MAX_USER_KEY` characters is replaced by ``+`` and 40 hex
    digits of its SHA-256 (``+`` never occurs in a spelled-out key).
    """
    out = []
    for ch in str(name):
        if ch in _KEEP:
            out.append(ch)
        else:
            out.append("".join(f"_{b:02x}" for b in ch.encode("utf-8")))
    key = "".join(out) or "_"
    if len(key) > MAX_USER_KEY:
        key = "+" + hashlib.sha256(str(name).encode("utf-8")).hexdigest()[:40]
    return key


def current_umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + fsync + rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp creates the file 0600; give it the permissions a plain open() would.
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))
