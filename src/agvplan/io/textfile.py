"""Reading a user's text file with one-line errors naming it."""

from __future__ import annotations

from pathlib import Path

from agvplan.errors import InputError

__all__ = ["read_text_file"]


def read_text_file(path: str | Path, what: str) -> str:
    """The UTF-8 text of ``path``; a missing file, a directory or binary content is an
    :class:`InputError` naming the file (``what`` names its kind: ``"map"``, ``"scen"``, ...)."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{what} file not found: {p}") from None
    except IsADirectoryError:
        raise InputError(f"{what} path is a directory: {p}") from None
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text file") from None
