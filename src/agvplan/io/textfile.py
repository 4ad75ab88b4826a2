"""Reading a user's text or JSON file with one-line errors naming it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from agvplan.errors import InputError

__all__ = ["read_json_file", "read_text_file"]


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
    except OSError as exc:
        raise InputError(f"cannot read {p}: {exc.strerror or exc}") from None


def read_json_file(path: str | Path, what: str) -> Any:
    """The parsed JSON of ``path``; unreadable files (see :func:`read_text_file`) and invalid
    JSON are an :class:`InputError` naming the file."""
    text = read_text_file(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON: {exc.msg} (line {exc.lineno})") from None
