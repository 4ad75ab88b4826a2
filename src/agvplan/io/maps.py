"""One entry point for every supported map format."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.io.matrix import parse_matrix_text, read_image, read_npy
from agvplan.io.movingai import parse_movingai_map
from agvplan.io.textfile import read_text_file

__all__ = ["load_map"]


def load_map(path: str | Path, *, connectivity: int = 8, corner_cutting: bool = False) -> GridMap:
    """Load a map file into a :class:`~agvplan.grid.GridMap`.

    Parameters
    ----------
    path : str or Path
        A MovingAI ``.map`` file, a 0/1 text matrix (any other text file), a ``.npy`` array or a
        black/white ``.png``/``.bmp``/``.gif`` image. The format is chosen by the content for text
        (a ``type`` header means MovingAI) and by the suffix otherwise.
    connectivity, corner_cutting
        The move model, see :class:`~agvplan.grid.GridMap`.

    Raises
    ------
    InputError
        The file is missing, empty or malformed; the message names the file and line.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"map file not found: {p}")
    if p.is_dir():
        raise InputError(f"map path is a directory: {p}")
    suffix = p.suffix.lower()
    moves: dict[str, Any] = {"connectivity": connectivity, "corner_cutting": corner_cutting}
    if suffix == ".npy":
        return GridMap(read_npy(p), p.stem, **moves)
    if suffix in (".png", ".bmp", ".gif", ".pgm", ".pbm", ".tif", ".tiff"):
        return GridMap(read_image(p), p.stem, **moves)
    text = read_text_file(p, "map")
    if not text.strip():
        raise InputError(f"{p}: empty map file")
    first = text.lstrip().split(None, 1)[0].lower()
    if suffix == ".map" or first == "type":
        return GridMap(parse_movingai_map(text, str(p)), p.stem, **moves)
    return GridMap(parse_matrix_text(text, str(p)), p.stem, **moves)
