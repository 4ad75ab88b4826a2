"""0/1 text matrices, ``.npy`` arrays and black/white images as grids.

Row 1 of a text matrix is the top row; ``1`` is an obstacle, ``0`` free. Values may be separated by
spaces, commas or nothing (``0010``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from agvplan.errors import InputError
from agvplan.io.atomic import atomic_write_text

__all__ = ["parse_matrix_text", "read_npy", "read_image", "write_matrix_text"]

_SEP = re.compile(r"[\s,;]+")


def parse_matrix_text(text: str, source: str = "<matrix>") -> np.ndarray:
    """Parse a 0/1 matrix; returns the boolean ``blocked`` array."""
    rows: list[list[bool]] = []
    first_line = 0
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        tokens = [t for t in _SEP.split(line) if t]
        if len(tokens) == 1 and len(tokens[0]) > 1:
            tokens = list(tokens[0])
        bad = [t for t in tokens if t not in ("0", "1")]
        if bad:
            raise InputError(f"{source}:{n}: unknown cell value {bad[0]!r} (expected 0 or 1)")
        if rows and len(tokens) != len(rows[0]):
            raise InputError(
                f"{source}:{n}: ragged row: {len(tokens)} values, row {first_line} has {len(rows[0])}"
            )
        if not rows:
            first_line = n
        rows.append([t == "1" for t in tokens])
    if not rows:
        raise InputError(f"{source}: empty map file")
    return np.array(rows, dtype=bool)


def write_matrix_text(blocked: np.ndarray, path: str | Path) -> None:
    """Write a boolean grid as a space-separated 0/1 matrix."""
    lines = [" ".join("1" if b else "0" for b in row) for row in np.asarray(blocked, dtype=bool)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def read_npy(path: Path) -> np.ndarray:
    """Read a 2-D ``.npy`` array; non-zero (or ``True``) is an obstacle."""
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: not a readable .npy array ({exc})") from None
    if arr.ndim != 2 or arr.size == 0:
        raise InputError(f"{path}: expected a non-empty 2-D array, got shape {arr.shape}")
    if arr.dtype.kind not in "biuf":
        raise InputError(f"{path}: unsupported dtype {arr.dtype}")
    return arr != 0


def read_image(path: Path) -> np.ndarray:
    """Read a black/white image: dark pixels (luminance < 50 %) are obstacles, one pixel a cell."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            lum = np.asarray(img.convert("L"), dtype=np.uint8)
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{path}: not a readable image ({exc})") from None
    if lum.size == 0:
        raise InputError(f"{path}: empty image")
    return lum < 128
