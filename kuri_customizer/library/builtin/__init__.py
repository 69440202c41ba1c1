"""Deterministic generators of the built-in library, one module per modality."""
