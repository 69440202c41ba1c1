"""Check a deployment bundle: schema, files and joint ranges (errors), velocities (warnings).

    problems = validate_bundle(Path("alice-bundle"))
    for p in problems: print(p)          # "error: signals.idle.kinetic: ..."

``validate_bundle`` never raises on any input: every failure becomes a :class:`Problem`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer.errors import KuriError
from kuri_customizer.export import media
from kuri_customizer.export.bundle import BundleReader
from kuri_customizer.export.schema import parse_json, schema_problems
from kuri_customizer.library.records import (
    JOINT_LABELS,
    JOINT_MAX,
    JOINT_MIN,
    JOINT_VELOCITY_LIMIT,
)

RANGE_TOLERANCE = 1e-6
"""Radians a sample may exceed a working range by (rounding in the CSV)."""


@dataclass(frozen=True)
class Problem:
    """One finding of :func:`validate_bundle`."""

    severity: str
    """``error`` (the robot cannot play it as is) or ``warning`` (it plays, imperfectly)."""
    where: str
    """The field (``signals.idle.kinetic.files.csv``) or file the problem is in."""
    message: str
    """One line saying what is wrong and what was expected."""

    @property
    def is_error(self) -> bool:
        """True for errors."""
        return self.severity == "error"

    def __str__(self) -> str:
        return f"{self.severity}: {self.where}: {self.message}"

    def to_json(self) -> dict[str, str]:
        """As a JSON object."""
        return {"severity": self.severity, "where": self.where, "message": self.message}


def _err(where: str, message: str) -> Problem:
    return Problem("error", where, " ".join(str(message).split()))


def _strip(where: str, message: str) -> str:
    """Drop a leading ``where:`` the message already carries."""
    prefix = f"{where}: "
    return message[len(prefix) :] if message.startswith(prefix) else message


def validate_bundle(path: Path | str) -> list[Problem]:
    """Every problem of the bundle at ``path`` (folder, .zip or signals.json), errors first.

    Never raises (an unexpected exception is reported as an error naming its type).
    """
    try:
        problems = _validate(Path(path))
    except Exception as exc:  # the contract: no traceback on any input
        problems = [_err(str(path), f"could not be checked ({type(exc).__name__}: {exc})")]
    return sorted(problems, key=lambda p: (not p.is_error,))


def _validate(path: Path) -> list[Problem]:
    try:
        reader = BundleReader(path)
    except KuriError as exc:
        return [_err(str(path), _strip(str(path), str(exc)))]
    with reader:
        name = reader.json_name
        try:
            doc = parse_json(reader.read(name), where=name)
        except KuriError as exc:
            return [_err(name, _strip(name, str(exc)))]
        found = schema_problems(doc)
        if found:
            return [_err(f"{name}: {field}", message) for field, message in found]
        problems: list[Problem] = []
        for signal, per in doc["signals"].items():
            for modality, entry in per.items():
                if entry is None:
                    continue
                where = f"signals.{signal}.{modality}"
                check = {"visual": _check_visual, "auditory": _check_auditory}.get(
                    modality, _check_kinetic
                )
                problems.extend(check(reader, where, entry))
        return problems


def _read(reader: BundleReader, where: str, name: str) -> tuple[bytes | None, list[Problem]]:
    try:
        return reader.read(name), []
    except KuriError as exc:
        return None, [_err(f"{where}: {name}", _strip(name, str(exc)))]


def _check_visual(reader: BundleReader, where: str, entry: dict[str, Any]) -> list[Problem]:
    problems: list[Problem] = []
    files = entry["files"]
    data, found = _read(reader, f"{where}.files.gif", files["gif"])
    problems += found
    if data is not None:
        try:
            media.read_gif(data, where=files["gif"], keep=False)
        except KuriError as exc:
            problems.append(_err(f"{where}.files.gif", str(exc)))
    size = (entry["height"], entry["width"])
    for i, name in enumerate(files["frames"]):
        data, found = _read(reader, f"{where}.files.frames[{i}]", name)
        problems += found
        if data is None:
            continue
        try:
            frame = media.read_png(data, where=name)
        except KuriError as exc:
            problems.append(_err(f"{where}.files.frames[{i}]", str(exc)))
            continue
        if frame.shape[:2] != size:
            problems.append(
                _err(
                    f"{where}.files.frames[{i}]",
                    f"{name}: {frame.shape[1]}x{frame.shape[0]} pixels; signals.json says "
                    f"{size[1]}x{size[0]}",
                )
            )
    if "webm" in files and not reader.exists(files["webm"]):
        problems.append(_err(f"{where}.files.webm", f"{files['webm']}: missing from the bundle"))
    return problems


def _check_auditory(reader: BundleReader, where: str, entry: dict[str, Any]) -> list[Problem]:
    name = entry["files"]["wav"]
    data, problems = _read(reader, f"{where}.files.wav", name)
    if data is None:
        return problems
    try:
        sound = media.read_wav(data, where=name, expected_samples=entry["samples"])
    except KuriError as exc:
        return [_err(f"{where}.files.wav", str(exc))]
    if sound.sample_rate != entry["sample_rate"]:
        problems.append(
            _err(
                f"{where}.sample_rate",
                f"{name} plays at {sound.sample_rate} Hz; signals.json says {entry['sample_rate']}",
            )
        )
    return problems


def _check_kinetic(reader: BundleReader, where: str, entry: dict[str, Any]) -> list[Problem]:
    name = entry["files"]["csv"]
    data, problems = _read(reader, f"{where}.files.csv", name)
    if data is None:
        return problems
    try:
        kin = media.read_kinetic_csv(data, where=name)
    except KuriError as exc:
        return [_err(f"{where}.files.csv", str(exc))]
    if len(kin.trajectory) != entry["samples"]:
        problems.append(
            _err(
                f"{where}.samples",
                f"{name} holds {len(kin.trajectory)} samples; signals.json says {entry['samples']}",
            )
        )
    problems.extend(trajectory_problems(kin.trajectory, kin.t, where=f"{where}: {name}"))
    return problems


def trajectory_problems(trajectory: np.ndarray, times: np.ndarray, *, where: str) -> list[Problem]:
    """Joint-range errors and velocity-limit warnings of one movement.

    Args:
        trajectory: shape (T, 3), radians [pan, tilt, eyelids].
        times: shape (T,), seconds, strictly increasing.
        where: the field or file to name.
    """
    problems = []
    traj = np.asarray(trajectory, dtype=np.float64)
    for j, label in enumerate(JOINT_LABELS):
        col = traj[:, j]
        low = col < JOINT_MIN[j] - RANGE_TOLERANCE
        high = col > JOINT_MAX[j] + RANGE_TOLERANCE
        if low.any() or high.any():
            i = int(np.argmax(low | high))
            problems.append(
                _err(
                    where,
                    f"{label} = {col[i]:.4f} rad at t = {times[i]:.3f} s (row {i + 1}) is outside "
                    f"the working range [{JOINT_MIN[j]:.2f}, {JOINT_MAX[j]:.2f}]"
                    f" ({int((low | high).sum())} samples)",
                )
            )
    if len(traj) >= 2:
        speed = np.abs(np.diff(traj, axis=0)) / np.diff(times)[:, None]
        for j, label in enumerate(JOINT_LABELS):
            over = speed[:, j] > JOINT_VELOCITY_LIMIT[j]
            if over.any():
                i = int(np.argmax(speed[:, j]))
                problems.append(
                    Problem(
                        "warning",
                        where,
                        f"{label} moves at up to {speed[i, j]:.2f} rad/s (t = {times[i]:.3f} s), "
                        f"over Kuri's {JOINT_VELOCITY_LIMIT[j]:.1f} rad/s limit in "
                        f"{int(over.sum())} steps; the robot will lag behind the timing",
                    )
                )
    return problems


def problems_json(problems: list[Problem]) -> str:
    """The problems as a JSON array."""
    return json.dumps([p.to_json() for p in problems], indent=2)
