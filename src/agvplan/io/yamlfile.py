"""Reading the YAML input files (scenarios, fleets, experiment specs) with one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from agvplan.errors import InputError
from agvplan.io.textfile import read_text_file

__all__ = ["read_yaml_mapping"]


def read_yaml_mapping(path: str | Path, what: str) -> dict[str, Any]:
    """Parse ``path`` as a YAML mapping; every failure is an :class:`InputError` naming the file.

    ``what`` names the kind of file in the messages (``"scenario"``, ``"fleet"``, ``"spec"``).
    """
    p = Path(path)
    text = read_text_file(p, what)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise InputError(f"{p}{line}: invalid YAML ({getattr(exc, 'problem', None) or exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{p}: a {what} file must be a YAML mapping")
    return data
