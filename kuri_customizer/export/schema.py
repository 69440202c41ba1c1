"""The versioned format of ``signals.json`` and its JSON Schema (signals.schema.json)."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any

from kuri_customizer.errors import ValidationError
from kuri_customizer.names import BehaviorRef, Modality

BUNDLE_FORMAT = "kuri-customizer-bundle"
"""Value of the ``format`` field."""
SCHEMA_VERSION = 1
"""The signals.json schema version this code writes and reads."""
SCHEMA_PATH = Path(__file__).with_name("signals.schema.json")

# -- limits of what a bundle may hold (docs/deployment.md, "Limits"); checked before decoding --
MAX_JSON_BYTES = 1 << 20
"""signals.json: at most 1 MiB (an exported one is a few KB)."""
MAX_MEMBER_BYTES = 64 << 20
"""Any file of a bundle (zip member or file in a folder): at most 64 MiB uncompressed."""
MAX_ZIP_RATIO = 100
"""A zip member may be at most 100x its compressed size ..."""
ZIP_RATIO_FREE_BYTES = 64 << 10
"""... once it is larger than 64 KiB (a small file cannot exhaust memory at any ratio)."""
MAX_ZIP_MEMBERS = 10_000
"""Entries in a zip bundle (an exported one has about 12 x 301)."""
MAX_FRAMES = 300
"""Frames of an animation (GIF or PNG list), as the importer's cap."""
MAX_SIDE = 1024
"""Width and height of a frame, pixels."""
MAX_SOUND_S = 60.0
"""Length of a sound, seconds (as the importer's cap)."""
MIN_SAMPLE_RATE, MAX_SAMPLE_RATE = 1000, 384_000
"""Sample rates a WAV may declare, Hz."""
MAX_CHANNELS = 8
"""Channels a WAV may declare."""
MAX_MOVEMENT_S = 120.0
"""Length of a head movement, seconds."""
MAX_MOVEMENT_SAMPLES = 120_000
"""Rows of a movement CSV (1 kHz over 120 s)."""
MAX_CSV_BYTES = 8 << 20
"""A movement CSV: at most 8 MiB (120,000 rows of four numbers fit in about 5 MB)."""


@functools.lru_cache(maxsize=1)
def load_schema() -> dict[str, Any]:
    """The JSON Schema of signals.json (shipped in the package)."""
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _where(path: Any) -> str:
    parts = [str(p) for p in path]
    return ".".join(parts) if parts else "(top level)"


class _ConstantError(ValueError):
    pass


def _reject_constant(name: str) -> Any:
    raise _ConstantError(name)


def parse_json(data: bytes, *, where: str) -> Any:
    """Decode JSON bytes.

    Raises:
        ValidationError: naming ``where``, the line and column.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValidationError(f"{where}: not UTF-8 text ({exc.reason})") from None
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except _ConstantError as exc:
        raise ValidationError(
            f"{where}: {exc.args[0]} is not valid JSON (numbers must be finite)"
        ) from None
    except json.JSONDecodeError as exc:
        raise ValidationError(
            f"{where}: invalid JSON at line {exc.lineno} column {exc.colno} ({exc.msg})"
        ) from None
    except RecursionError:
        raise ValidationError(f"{where}: JSON nested too deeply") from None


def schema_problems(doc: Any) -> list[tuple[str, str]]:
    """Every schema violation of a parsed signals.json as ``(field, message)``.

    A wrong ``schema_version`` is reported alone (the rest would be noise).
    """
    import jsonschema

    if not isinstance(doc, dict):
        return [("(top level)", f"expected a JSON object, got {type(doc).__name__}")]
    version = doc.get("schema_version")
    if version != SCHEMA_VERSION or isinstance(version, bool):
        return [
            (
                "schema_version",
                f"{version!r} is not supported; expected {SCHEMA_VERSION} "
                "(export the bundle again with this version)",
            )
        ]
    bad = _non_finite(doc, [])
    if bad:
        return [(_where(bad), "numbers must be finite")]
    validator = jsonschema.Draft202012Validator(load_schema())
    out = []
    try:
        errors = sorted(validator.iter_errors(doc), key=lambda e: list(map(str, e.absolute_path)))
    except RecursionError:
        return [("(top level)", "JSON nested too deeply")]
    for err in errors:
        err = _deepest(err)
        message = " ".join(err.message.split())
        if err.validator == "maxItems" and isinstance(err.instance, list):
            message = f"{len(err.instance)} entries; the limit is {err.validator_value}"
        elif err.validator == "uniqueItems" and isinstance(err.instance, list):
            message = "lists the same file more than once; each entry must be distinct"
        elif err.validator == "maximum":
            message = f"{err.instance!r} is over the limit of {err.validator_value}"
        if len(message) > 160:
            message = message[:157] + "..."
        out.append((_where(err.absolute_path), message))
    if not out:
        out.extend(_semantic_problems(doc))
    return out


def _non_finite(value: Any, path: list[Any], depth: int = 0) -> list[Any] | None:
    """The path of the first non-finite number in a parsed document, or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return path
    if depth > 64:
        return None
    if isinstance(value, dict):
        items: Any = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return None
    for key, child in items:
        found = _non_finite(child, [*path, key], depth + 1)
        if found is not None:
            return found
    return None


def _deepest(err: Any) -> Any:
    """For a oneOf/anyOf failure, the sub-error that says what is wrong (deepest path, not the
    "is not of type 'null'" of the null branch)."""
    while err.context:
        subs = [
            e for e in err.context if not (e.validator == "type" and e.validator_value == "null")
        ]
        if not subs:
            break
        err = max(subs, key=lambda e: len(e.absolute_path))
    return err


def _semantic_problems(doc: dict[str, Any]) -> list[tuple[str, str]]:
    """What the schema cannot say: refs parse and match their slot's modality."""
    out = []
    for signal, per in doc["signals"].items():
        for modality, entry in per.items():
            if entry is None:
                continue
            where = f"signals.{signal}.{modality}.ref"
            try:
                ref = BehaviorRef.parse(entry["ref"], field=where)
            except ValidationError as exc:
                out.append((where, str(exc)))
                continue
            if ref.modality is not Modality(modality):
                out.append(
                    (where, f"{ref} is a {ref.modality.value} behavior in the {modality} slot")
                )
            if modality == "auditory" and entry["samples"] > MAX_SOUND_S * entry["sample_rate"]:
                out.append(
                    (
                        f"signals.{signal}.auditory.samples",
                        f"{entry['samples']} samples at {entry['sample_rate']} Hz is "
                        f"{entry['samples'] / entry['sample_rate']:.1f} s; the limit is "
                        f"{MAX_SOUND_S:g} s",
                    )
                )
            if modality == "visual" and len(entry["files"]["frames"]) != entry["frame_count"]:
                out.append(
                    (
                        f"signals.{signal}.visual.files.frames",
                        f"{len(entry['files']['frames'])} frames listed; frame_count says "
                        f"{entry['frame_count']}",
                    )
                )
    return out


def read_signals_json(data: bytes, *, where: str = "signals.json") -> dict[str, Any]:
    """Parse and check a signals.json; returns the document.

    Raises:
        ValidationError: the first problem, naming its field.
    """
    doc = parse_json(data, where=where)
    problems = schema_problems(doc)
    if problems:
        field, message = problems[0]
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise ValidationError(f"{where}: {field}: {message}{more}")
    return doc
