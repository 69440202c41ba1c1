"""Versioned feature-model files under ``models/features/`` of the data directory.

Layout::

    models/features/<name>/v0003.pt       one trained version (torch.save of meta + weights)
    models/features/<name>/current.json   {"version": 3}: the version in use

``<name>`` is ``<scope>.<modality>.<signal|all>.<method>.d<dim>`` with scope ``population``,
``user-<name>`` or ``pretrained``. A new version is written to a temporary file and renamed,
then ``current.json`` is replaced the same way: a run interrupted at any moment leaves the
previous version in use. Refer to a model as ``NAME`` (current version), ``NAME@3`` / ``NAME@v3``
(one version) or a path to a ``.pt`` file.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from kuri_customizer import paths
from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.learning.features.encoders import FeatureNet, make_net
from kuri_customizer.names import Modality, Signal, parse_modality

FORMAT = "kuri-feature-model/1"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,160}$")
_VERSION_RE = re.compile(r"^v(\d{4,})\.pt$")


def model_name(scope: str, modality: Modality, signal: Signal | None, method: str, dim: int) -> str:
    """``<scope>.<modality>.<signal|all>.<method>.d<dim>``."""
    return f"{scope}.{modality.value}.{signal.value if signal else 'all'}.{method}.d{int(dim)}"


def user_scope(user: str) -> str:
    """The scope of a user's personal models: ``user-`` + :func:`paths.user_file_key` (an
    injective spelling, so ``a/b``, ``a_b`` and ``a.b`` never share a model)."""
    return "user-" + paths.user_file_key(str(user))


def features_dir(root: Path) -> Path:
    """``models/features`` of a data directory."""
    path = paths.models_dir(Path(root)) / "features"
    path.mkdir(parents=True, exist_ok=True)
    return path


@dataclass
class FeatureModel:
    """A loaded feature model: metadata and its network."""

    meta: dict[str, Any]
    """name, version, method, modality, signal, dim, data_fingerprint, library_version,
    metrics, config, created, ..."""
    net: FeatureNet
    """The network (eval mode)."""
    path: Path | None = None
    """The file it came from."""
    digest: str = ""
    """SHA-256 prefix of the file's bytes (changes with every new version)."""
    _lock: Any = field(default=None, repr=False)

    @property
    def name(self) -> str:
        """The model's name."""
        return str(self.meta["name"])

    @property
    def version(self) -> int:
        """Its version number."""
        return int(self.meta["version"])

    @property
    def modality(self) -> Modality:
        """The modality it encodes."""
        return parse_modality(self.meta["modality"])

    @property
    def dim(self) -> int:
        """Feature size d."""
        return int(self.meta["dim"])

    @property
    def key(self) -> str:
        """``name@vN-digest``: identifies these exact weights (embedding cache key)."""
        return f"{self.name}@v{self.version}-{self.digest[:10]}"

    def embed(self, x: np.ndarray, *, batch_size: int = 512) -> np.ndarray:
        """Features of encoder inputs ``x`` (N, *input shape) → (N, d) float32."""
        xt = torch.as_tensor(np.asarray(x, dtype=np.float32))
        return self.net.embed(xt, batch_size=batch_size).numpy().astype(np.float32)


def _serialize(meta: dict[str, Any], net: FeatureNet) -> bytes:
    buf = io.BytesIO()
    state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    torch.save({"format": FORMAT, "meta": meta, "state": state}, buf)
    return buf.getvalue()


def _plain(meta: dict[str, Any]) -> dict[str, Any]:
    """``meta`` as plain JSON types (numpy scalars → numbers; NaN → None; others → str), so
    the file loads with ``torch.load(weights_only=True)``."""

    def default(obj: Any) -> Any:
        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        return str(obj)

    def nan_to_none(obj: Any) -> Any:
        if isinstance(obj, float) and obj != obj:
            return None
        if isinstance(obj, dict):
            return {k: nan_to_none(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [nan_to_none(v) for v in obj]
        return obj

    return nan_to_none(json.loads(json.dumps(meta, default=default)))


def versions(root: Path, name: str) -> list[int]:
    """Stored versions of ``name``, ascending."""
    d = features_dir(root) / name
    if not d.is_dir():
        return []
    return sorted(int(m.group(1)) for p in d.iterdir() if (m := _VERSION_RE.match(p.name)))


def current_version(root: Path, name: str) -> int | None:
    """The version in use (``current.json``), or None when the model has none."""
    ptr = features_dir(root) / name / "current.json"
    if not ptr.is_file():
        return None
    try:
        v = int(json.loads(ptr.read_text())["version"])
    except (ValueError, KeyError, TypeError, json.JSONDecodeError):
        raise ValidationError(f'{ptr}: corrupt; expected {{"version": N}}') from None
    return v if (features_dir(root) / name / f"v{v:04d}.pt").is_file() else None


def save_model(root: Path, net: FeatureNet, meta: dict[str, Any]) -> FeatureModel:
    """Write ``net`` as the next version of ``meta['name']`` and make it current (atomically).

    Args:
        root: the data directory.
        net: the trained network.
        meta: at least ``name``; ``version`` and ``created`` are filled in here.
    """
    name = str(meta["name"])
    if not _NAME_RE.match(name):
        raise ValidationError(f"model name {name!r}: letters, digits and _.+- only")
    d = features_dir(root) / name
    d.mkdir(parents=True, exist_ok=True)
    version = (versions(root, name) or [0])[-1] + 1
    meta = {
        **meta,
        "version": version,
        "created": time.time(),
        "modality": net.modality.value,
        "method": net.method,
        "dim": net.dim,
        "format": FORMAT,
    }
    meta = _plain(meta)
    data = _serialize(meta, net)
    path = d / f"v{version:04d}.pt"
    paths.atomic_write_bytes(path, data)
    paths.atomic_write_text(d / "current.json", json.dumps({"version": version}) + "\n")
    net.eval()
    return FeatureModel(meta, net, path, hashlib.sha256(data).hexdigest()[:16])


def load_file(path: Path) -> FeatureModel:
    """Load one model file.

    Raises:
        NotFoundError: no such file.
        ValidationError: not a feature-model file.
    """
    path = Path(path)
    if not path.is_file():
        raise NotFoundError(f"model file {path}: not found")
    data = path.read_bytes()
    try:
        obj = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
        if obj.get("format") != FORMAT:
            raise ValueError("format")
        meta = obj["meta"]
        net = make_net(
            parse_modality(meta["modality"]), int(meta["dim"]), str(meta["method"]), seed=0
        )
        net.load_state_dict(obj["state"])
    except Exception as exc:
        raise ValidationError(
            f"model file {path}: not a {FORMAT} file ({type(exc).__name__})"
        ) from None
    net.eval()
    return FeatureModel(dict(meta), net, path, hashlib.sha256(data).hexdigest()[:16])


def resolve(root: Path, spec: str | Path) -> Path:
    """The file of ``NAME``, ``NAME@N`` / ``NAME@vN`` or a path.

    Raises:
        NotFoundError: naming the model and how to list models.
    """
    text = str(spec)
    if text.endswith(".pt") or "/" in text or Path(text).is_file():
        return Path(text)
    name, _, ver = text.partition("@")
    if ver:
        try:
            v: int | None = int(ver.lstrip("v"))
        except ValueError:
            raise ValidationError(f"--model {text!r}: version must be a number (NAME@3)") from None
    else:
        v = current_version(root, name)
    path = features_dir(root) / name / f"v{(v or 0):04d}.pt"
    if v is None or not path.is_file():
        raise NotFoundError(
            f"model {text!r}: not found in {features_dir(root)} (see `kuri-customizer models`)"
        )
    return path


def load_model(root: Path, spec: str | Path) -> FeatureModel:
    """Load ``NAME`` (current version), ``NAME@N`` or a model file path."""
    return load_file(resolve(root, spec))


def list_models(root: Path) -> list[dict[str, Any]]:
    """Every model name with its current version, versions and headline metrics."""
    out = []
    for d in sorted(p for p in features_dir(root).iterdir() if p.is_dir()):
        vs = versions(root, d.name)
        cur = current_version(root, d.name)
        if not vs:
            continue
        meta: dict[str, Any] = {}
        if cur is not None:
            try:
                meta = load_file(d / f"v{cur:04d}.pt").meta
            except ValidationError:
                meta = {}
        out.append(
            {
                "name": d.name,
                "current": cur,
                "versions": vs,
                "val_acc": meta.get("metrics", {}).get("val_acc"),
                "created": meta.get("created"),
            }
        )
    return out


def find_current(
    root: Path, *, scope: str, modality: Modality, signal: Signal | None = None
) -> FeatureModel | None:
    """The newest current model of ``scope`` for (modality, signal), any method or size."""
    prefix = f"{scope}.{modality.value}.{signal.value if signal else 'all'}."
    best: tuple[float, Path] | None = None
    for d in features_dir(root).iterdir():
        if not d.name.startswith(prefix):
            continue
        v = current_version(root, d.name)
        if v is None:
            continue
        p = d / f"v{v:04d}.pt"
        t = p.stat().st_mtime
        if best is None or t > best[0]:
            best = (t, p)
    return load_file(best[1]) if best else None
