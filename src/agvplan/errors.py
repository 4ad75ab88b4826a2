"""Exception types. Bad input raises :class:`InputError`, a ``ValueError`` whose message names
the file, line or field; the CLI prints it as one line and exits with code 2."""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Invalid user input: a malformed file, an illegal cell, an unknown or out-of-range option."""
