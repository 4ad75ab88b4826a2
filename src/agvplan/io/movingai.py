"""MovingAI benchmark formats: ``.map`` grids and ``.scen`` scenario files.

See https://movingai.com/benchmarks/formats.html. Terrain characters: ``.`` and ``G`` passable,
``S`` swamp (passable), ``@`` and ``O`` out of bounds, ``T`` trees and ``W`` water (not passable
from regular terrain); every one of them is accepted and anything else is an error.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.io.atomic import atomic_write_text
from agvplan.io.textfile import read_text_file

__all__ = ["PASSABLE", "BLOCKED", "ScenRow", "read_movingai_map", "read_scen", "write_movingai_map"]

PASSABLE = frozenset(".GS")
BLOCKED = frozenset("@OTW")


def parse_movingai_map(text: str, source: str = "<map>") -> np.ndarray:
    """Parse the text of a ``.map`` file into a boolean ``blocked`` array (``True`` = obstacle)."""
    lines = text.splitlines()  # universal newlines: CRLF street maps parse too
    header: dict[str, str] = {}
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        if line.lower() == "map":
            break
        parts = line.split()
        if len(parts) != 2:
            raise InputError(f"{source}:{i}: bad header line {line!r}")
        header[parts[0].lower()] = parts[1]
    else:
        raise InputError(f"{source}: no 'map' line ending the header")
    for key in ("type", "height", "width"):
        if key not in header:
            raise InputError(f"{source}: header has no '{key}' line")
    try:
        height, width = int(header["height"]), int(header["width"])
    except ValueError:
        raise InputError(f"{source}: height/width must be integers") from None
    if height <= 0 or width <= 0:
        raise InputError(f"{source}: height and width must be positive")
    rows = lines[i : i + height]
    rest = [r for r in lines[i + height :] if r.strip()]
    if len(rows) < height:
        raise InputError(f"{source}: header says {height} rows, file has {len(rows)}")
    if rest:
        raise InputError(f"{source}: {len(rest)} extra non-empty lines after the {height} map rows")
    blocked = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        if len(row) != width:
            raise InputError(
                f"{source}:{i + r + 1}: row has {len(row)} characters, header says {width}"
            )
        for c, ch in enumerate(row):
            if ch in BLOCKED:
                blocked[r, c] = True
            elif ch not in PASSABLE:
                raise InputError(f"{source}:{i + r + 1}: unknown terrain character {ch!r}")
    return blocked


def read_movingai_map(path: str | Path, **moves: Any) -> GridMap:
    """Read a MovingAI ``.map`` file. Keyword arguments set the move model (see :class:`GridMap`)."""
    path = Path(path)
    blocked = parse_movingai_map(read_text_file(path, "map"), str(path))
    return GridMap(blocked, path.stem, **moves)


def write_movingai_map(grid: GridMap, path: str | Path) -> None:
    """Write ``grid`` as a MovingAI ``.map`` file (``.`` free, ``@`` blocked)."""
    lines = ["type octile", f"height {grid.height}", f"width {grid.width}", "map"]
    lines += ["".join("@" if b else "." for b in row) for row in grid.blocked]
    atomic_write_text(path, "\n".join(lines) + "\n")


@dataclass(frozen=True)
class ScenRow:
    """One row of a ``.scen`` file (0-based ``row`` index among the data rows)."""

    row: int
    bucket: int
    map_name: str
    map_width: int
    map_height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def read_scen(path: str | Path) -> list[ScenRow]:
    """Read a MovingAI ``.scen`` file (``version 1`` or ``version 1.0``)."""
    path = Path(path)
    text = read_text_file(path, "scen")
    lines = text.splitlines()
    if not lines or not lines[0].strip().lower().startswith("version"):
        raise InputError(f"{path}:1: expected a 'version 1' line")
    rows: list[ScenRow] = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split("\t") if "\t" in line else line.split()
        if len(f) != 9:
            raise InputError(f"{path}:{n}: expected 9 fields, got {len(f)}")
        try:
            rows.append(
                ScenRow(
                    row=len(rows),
                    bucket=int(f[0]),
                    map_name=f[1],
                    map_width=int(f[2]),
                    map_height=int(f[3]),
                    start=(int(f[4]), int(f[5])),
                    goal=(int(f[6]), int(f[7])),
                    optimal_length=float(f[8]),
                )
            )
        except ValueError:
            raise InputError(f"{path}:{n}: malformed field in {line!r}") from None
    return rows
