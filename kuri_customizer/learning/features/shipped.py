"""Files shipped with the package so that a fresh install suggests at once (no training).

    .venv/bin/python -m kuri_customizer.learning.features.shipped            # remake every file
    .venv/bin/python -m kuri_customizer.learning.features.shipped --check    # compare, write nothing
    .venv/bin/python -m kuri_customizer.learning.features.shipped --words-only   # the word table only
    .venv/bin/python -m kuri_customizer.learning.features.shipped --text-only    # the kinetic text rows only

Everything here is made by our own code from the **built-in library only** (never from study
data), deterministically (seed 0, one torch thread):

- ``shipped/pretrained.<modality>.pt``: the default self-supervised model of each modality
  (:mod:`kuri_customizer.learning.features.pretrained`: ``ae``, d = 16, the fixed epochs), in the
  feature-model file format with ``created`` = 0, so the bytes are the same on every remake;
- ``shipped/pretrained.<modality>.npz``: that model's features of every built-in behavior
  (ids, float32 (N, 16)), with the built-in source version and the inputs version they belong
  to;
- ``shipped/signal_words.npz``: each built-in word's affinity to each signal under the text
  model (:func:`kuri_customizer.learning.preference.priors.word_affinities`), so the signal prior needs
  the text model only for the words of imported collections;
- ``shipped/text.kinetic.npz``: the text block of the app's kinetic features ([tags | text],
  :mod:`kuri_customizer.learning.features.textfeatures`) for every built-in movement: MiniLM
  on "name. tags", seeded projection to 32-d (ids, float32 (N, 32)), with the built-in source
  version, so the built-in library needs no model run.

A shipped file is used only when its versions match the library's (a new built-in recipe
version or encoder-input version falls back to training at first use, as before).
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import re
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kuri_customizer import paths
from kuri_customizer.learning.features.inputs import INPUTS_VERSION, library_inputs
from kuri_customizer.learning.features.signal_words import (
    VOCAB_VERSION,
    behavior_words,
    word_affinities,
)
from kuri_customizer.learning.features.textfeatures import make_text_file, text_file
from kuri_customizer.library import open_library
from kuri_customizer.names import BUILTIN, MODALITIES, Modality

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import LibraryReader

SHIPPED_DIR = Path(__file__).resolve().parent / "shipped"
"""Where the shipped files live (package data)."""

WORDS_FILE = SHIPPED_DIR / "signal_words.npz"

TEXT_MODALITIES = (Modality.KINETIC,)
"""The modalities whose built-in text rows are shipped (the ones whose app features hold a
text block)."""


def model_file(modality: Modality) -> Path:
    """The shipped default model of ``modality``."""
    return SHIPPED_DIR / f"pretrained.{modality.value}.pt"


def features_file(modality: Modality) -> Path:
    """The shipped built-in features of ``modality``."""
    return SHIPPED_DIR / f"pretrained.{modality.value}.npz"


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def shipped_model_bytes(modality: Modality, source_version: str | None) -> bytes | None:
    """The shipped model file's bytes when it was made for ``source_version`` of the built-in
    modality and the current encoder inputs; else None."""
    path, feats = model_file(modality), features_file(modality)
    if source_version is None or not path.is_file() or not feats.is_file():
        return None
    meta = _features_meta(feats)

    if meta.get("source_version") != source_version or meta.get("inputs_version") != INPUTS_VERSION:
        return None
    data = path.read_bytes()
    return data if _digest(data) == meta.get("model_digest") else None


def _features_meta(path: Path) -> dict[str, Any]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return dict(json.loads(str(z["meta"])))
    except (OSError, ValueError, KeyError):
        return {}


def shipped_features(modality: Modality, model_digest: str, refs: list[Any]) -> np.ndarray | None:
    """The shipped features of ``refs`` (library order) when they were made by the model of
    ``model_digest`` and every ref is a built-in behavior they hold; else None."""
    path = features_file(modality)
    if not path.is_file() or any(r.collection != BUILTIN for r in refs):
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            ids, feats = z["ids"], z["feats"]
    except (OSError, ValueError, KeyError):
        return None
    if meta.get("model_digest") != model_digest:
        return None
    row = {int(i): k for k, i in enumerate(ids)}
    if any(r.id not in row for r in refs):
        return None
    return np.asarray(feats[[row[r.id] for r in refs]], dtype=np.float32)


def shipped_words() -> dict[str, tuple[np.ndarray, tuple[str, ...]]]:
    """word → (affinity to each signal (4,), the closest vocabulary word per signal); empty
    when the file is absent or made for another vocabulary version."""

    if not WORDS_FILE.is_file():
        return {}
    try:
        with np.load(WORDS_FILE, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            aff = z["affinity"].astype(np.float64)
    except (OSError, ValueError, KeyError):
        return {}
    if meta.get("vocab_version") != VOCAB_VERSION:
        return {}
    words, best = meta["words"], meta["best"]
    return {w: (aff[i], tuple(best[i])) for i, w in enumerate(words)}


DEFAULT_NAME = "pretrained.{modality}.all.ae.d16"
"""Name of the default model (as :func:`kuri_customizer.learning.features.pretrained.pretrained_name`
gives it; spelled out here so this path needs no torch)."""

_FAST: dict[tuple[str, str, str, str], tuple[list[Any], np.ndarray]] = {}


def default_features(
    data_dir: Path, lib: LibraryReader, modality: Modality, *, user: str | None = None
) -> tuple[list[Any], np.ndarray] | None:
    """The default features of ``modality`` without loading torch, when they are the shipped
    ones: no personal or population model exists for it, the library holds only built-in
    behaviors of it, and the default model is (or, installed now, becomes) the shipped file.
    None otherwise (the caller goes through
    :func:`kuri_customizer.learning.features.embeddings.library_embeddings`). The same array is
    returned for the same library version."""

    root = Path(data_dir)
    fdir = paths.models_dir(root) / "features"
    scopes = ["population."]
    if user:
        scopes.append("user-" + re.sub(r"[^A-Za-z0-9_+-]", "_", str(user)) + ".")
    if fdir.is_dir() and any(
        d.name.startswith(sc + modality.value + ".") for d in fdir.iterdir() for sc in scopes
    ):
        return None
    name = DEFAULT_NAME.format(modality=modality.value)
    key = (str(root), str(lib.version), modality.value, name)
    hit = _FAST.get(key)
    if hit is not None:
        return hit
    ptr = fdir / name / "current.json"
    if ptr.is_file():
        try:
            version = int(json.loads(ptr.read_text())["version"])
            data = (fdir / name / f"v{version:04d}.pt").read_bytes()
        except (OSError, ValueError, KeyError, TypeError):
            return None
    else:
        shipped = shipped_model_bytes(modality, lib.source_version(BUILTIN, modality))
        if shipped is None:
            return None
        refs = list(lib.refs(modality))
        if any(r.collection != BUILTIN for r in refs):
            return None
        install_model(root, name, shipped)
        data = shipped
    refs = list(lib.refs(modality))
    feats = shipped_features(modality, _digest(data), refs)
    if feats is None:
        return None
    feats.setflags(write=False)
    _FAST[key] = (refs, feats)
    return refs, feats


def install_model(root: Path, name: str, data: bytes) -> Path:
    """Write shipped model bytes as the current version of ``name`` in ``root`` (atomic)."""
    d = paths.models_dir(Path(root)) / "features" / name
    d.mkdir(parents=True, exist_ok=True)
    found = [int(p.stem[1:]) for p in d.glob("v*.pt") if p.stem[1:].isdigit()]
    version = max(found, default=0) + 1
    path = d / f"v{version:04d}.pt"
    paths.atomic_write_bytes(path, data)
    paths.atomic_write_text(d / "current.json", json.dumps({"version": version}) + "\n")
    return path


# ------------------------------------------------------------------------------ remaking
def write_model_files(
    out_dir: Path,
    modality: Modality,
    net: Any,
    meta: dict[str, Any],
    table: Any,
    source_version: str | None,
) -> tuple[bytes, np.ndarray]:
    """Write a trained default model (weights rounded to float16, which halves the file) and
    the features of ``table`` under the rounded weights; returns (model bytes, features)."""
    import torch

    from kuri_customizer.learning.features.models import FORMAT, FeatureModel, _plain

    with torch.no_grad():
        for t in list(net.parameters()) + list(net.buffers()):
            if t.is_floating_point():
                t.copy_(t.half().float())
    meta = _plain({**meta, "version": 1, "created": 0.0, "modality": modality.value,
                   "method": net.method, "dim": net.dim, "format": FORMAT,
                   "source": "shipped"})  # fmt: skip
    state = {
        k: (v.detach().half() if v.is_floating_point() else v.detach().clone())
        for k, v in net.state_dict().items()
    }
    buf = io.BytesIO()
    torch.save({"format": FORMAT, "meta": meta, "state": state}, buf)
    data = buf.getvalue()
    paths.atomic_write_bytes(out_dir / model_file(modality).name, data)
    feats = FeatureModel(meta, net.eval()).embed(table.x)
    fmeta = {"source_version": source_version, "inputs_version": INPUTS_VERSION,
             "model_digest": _digest(data), "dim": int(net.dim)}  # fmt: skip
    out = io.BytesIO()
    np.savez_compressed(
        out,
        meta=np.array(json.dumps(fmeta)),
        ids=np.array([r.id for r in table.refs], dtype=np.int32),
        feats=feats,
    )
    paths.atomic_write_bytes(out_dir / features_file(modality).name, out.getvalue())
    return data, feats


def make_files(
    data_dir: Path,
    out_dir: Path = SHIPPED_DIR,
    *,
    modalities: Sequence[Modality] = MODALITIES,
    words: bool = True,
    text: Sequence[Modality] = TEXT_MODALITIES,
) -> dict[str, str]:
    """Train, embed and write the shipped files into ``out_dir``; returns name → digest
    (names: a modality, ``signal_words``, ``text.<modality>`` for each of ``text``).

    ``data_dir`` must hold the built-in library only (a fresh one is built when empty).
    """
    import torch

    from kuri_customizer.learning.features.pretrained import train_default

    torch.set_num_threads(1)
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = open_library(data_dir, build=True, progress=True)
    done: dict[str, str] = {}
    vocab: set[str] = set()
    try:
        if any(c["collection"] != BUILTIN for c in lib.collections()):
            raise SystemExit(f"{data_dir}: holds imported collections; use a fresh one")
        for m in MODALITIES:
            vocab.update(
                w
                for b in lib.get_many(lib.refs(m))
                for w in behavior_words(b.name, b.tags, b.description)
            )
        for m in modalities:
            table = library_inputs(data_dir, lib, m)
            net, meta = train_default(table, m)
            data, feats_np = write_model_files(
                out_dir, m, net, meta, table, lib.source_version(BUILTIN, m)
            )
            done[m.value] = _digest(data)
            print(f"{m.value}: model {_digest(data)}, features {feats_np.shape}", file=sys.stderr)
        for m in text:
            data, rows = make_text_file(lib, m, out_dir)
            done[f"text.{m.value}"] = _digest(data)
            print(f"text.{m.value}: {rows.shape}", file=sys.stderr)
    finally:
        lib.close()
    if not words:
        return done
    ordered = sorted(vocab)
    aff, best = word_affinities(ordered)
    buf = io.BytesIO()
    meta = {"vocab_version": VOCAB_VERSION, "words": ordered,
            "best": [[best[j][i] for j in range(len(best))] for i in range(len(ordered))]}  # fmt: skip
    np.savez_compressed(buf, meta=np.array(json.dumps(meta)), affinity=aff.astype(np.float32))
    paths.atomic_write_bytes(out_dir / WORDS_FILE.name, buf.getvalue())
    done["signal_words"] = _digest(buf.getvalue())
    return done


def same_content(a: Path, b: Path, name: str, *, atol: float = 1e-5) -> bool:
    """Whether folders ``a`` and ``b`` hold the same shipped ``name`` (a modality or
    ``signal_words``): equal weights and features within ``atol``, or the same word table."""
    import torch

    def arrays(path: Path) -> dict[str, Any]:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    if name.startswith("text."):
        m = Modality(name[len("text.") :])
        x, y = arrays(text_file(m, a)), arrays(text_file(m, b))
        return (
            json.loads(str(x["meta"])) == json.loads(str(y["meta"]))
            and bool(np.array_equal(x["ids"], y["ids"]))
            and bool(np.allclose(x["feats"], y["feats"], atol=1e-4))
        )
    if name == "signal_words":
        x, y = arrays(a / WORDS_FILE.name), arrays(b / WORDS_FILE.name)
        mx, my = json.loads(str(x["meta"])), json.loads(str(y["meta"]))
        return mx["words"] == my["words"] and bool(
            np.allclose(x["affinity"], y["affinity"], atol=1e-3)
        )
    m = Modality(name)
    sa = torch.load(a / model_file(m).name, map_location="cpu", weights_only=True)["state"]
    sb = torch.load(b / model_file(m).name, map_location="cpu", weights_only=True)["state"]
    if sa.keys() != sb.keys() or not all(
        torch.allclose(sa[k].float(), sb[k].float(), atol=atol) for k in sa
    ):
        return False
    fa, fb = arrays(a / features_file(m).name), arrays(b / features_file(m).name)
    return bool(np.array_equal(fa["ids"], fb["ids"])) and bool(
        np.allclose(fa["feats"], fb["feats"], atol=1e-4)
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Remake (or --check) the shipped default features.")
    ap.add_argument("--data-dir", type=Path, default=None, help="a data dir (default: temporary)")
    ap.add_argument("--out", type=Path, default=SHIPPED_DIR)
    ap.add_argument("--check", action="store_true", help="remake into a temporary folder and "
                    "compare with --out; exit 1 when a file differs")  # fmt: skip
    ap.add_argument("--modality", action="append", default=None, help="only these (repeatable)")
    ap.add_argument("--words-only", action="store_true", help="only the signal word table (no "
                    "training: after a change of the signal vocabulary)")  # fmt: skip
    ap.add_argument("--text-only", action="store_true", help="only the kinetic text rows (no "
                    "training: after a change of the built-in names or tags)")  # fmt: skip
    args = ap.parse_args(argv)
    root = args.data_dir or Path(tempfile.mkdtemp(prefix="kuri-shipped-"))
    mods = [Modality(m) for m in args.modality] if args.modality else list(MODALITIES)
    text = [m for m in TEXT_MODALITIES if m in mods]
    if args.words_only or args.text_only:
        mods = []
        text = [] if args.words_only else list(TEXT_MODALITIES)
    out = Path(tempfile.mkdtemp(prefix="kuri-shipped-out-")) if args.check else args.out
    words = (args.modality is None and not args.text_only) or args.words_only
    made = make_files(root, out, modalities=mods, words=words, text=text)
    bad = 0
    for name, digest in made.items():
        if not args.check:
            print(f"{name}: {digest}")
            continue
        same = same_content(args.out, out, name)
        bad += not same
        print(f"{name}: {'matches' if same else 'DIFFERS from'} the files in {args.out}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
