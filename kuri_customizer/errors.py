"""Errors that reach a user: one line, naming the file or field and what was expected."""

from __future__ import annotations


class KuriError(Exception):
    """An error caused by input or state the user controls; the CLI prints it as one line.

    The message must name the offending file, field or reference and say what was expected.
    """

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class NotFoundError(KuriError):
    """A behavior, user, model or file that was asked for does not exist."""


class ValidationError(KuriError):
    """Input that exists but is malformed (bad JSON, out-of-range joints, wrong schema...)."""
