"""Grid world model: occupancy, the move model and the paper's cell numbering (SPEC 1).

Coordinates everywhere in the API are MovingAI's ``(x, y)``: ``x`` is the column, ``y`` the row
counted from the top, both 0-based; arrays are indexed ``blocked[y, x]``. The paper's 1-based
coordinates (x to the right, y upwards) and serial numbers ``m`` (Eq. 1, corrected as in SPEC 1.1)
convert through :meth:`GridMap.to_paper`, :meth:`GridMap.from_paper`, :meth:`GridMap.serial` and
:meth:`GridMap.from_serial`.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable, Sequence
from typing import Any, overload

import numpy as np

from agvplan.errors import InputError

__all__ = ["DIRECTIONS", "DIR_COSTS", "GridMap", "direction_index"]

#: The eight king moves ``(dx, dy)``, counter-clockwise from east as seen on screen (y points
#: down, so "north" is ``dy = -1``). Direction ``d`` and ``(d + 4) % 8`` are opposite; the
#: angle between ``d1`` and ``d2`` is ``45 * min(|d1 - d2|, 8 - |d1 - d2|)`` degrees. Even
#: indices are the orthogonal moves used under 4-connectivity.
DIRECTIONS: tuple[tuple[int, int], ...] = (
    (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1),
)
#: Step cost of each direction: 1 orthogonal, sqrt(2) diagonal.
DIR_COSTS = np.array([1.0 if dx == 0 or dy == 0 else math.sqrt(2.0) for dx, dy in DIRECTIONS])

_DIR_OF = {d: i for i, d in enumerate(DIRECTIONS)}


def direction_index(dx: int, dy: int) -> int:
    """Index into :data:`DIRECTIONS` of the unit move ``(dx, dy)``; ``-1`` if it is not a king move."""
    return _DIR_OF.get((dx, dy), -1)


Cell = tuple[int, int]


class GridMap:
    """A static occupancy grid with its move model.

    Parameters
    ----------
    blocked : array_like of bool, shape (height, width)
        ``True`` where a cell is an obstacle (the paper's black cells, value 1).
    name : str
        A label used in results and plots (usually the file stem).
    connectivity : {8, 4}
        8: king moves with costs 1 and sqrt(2); 4: orthogonal moves only.
    corner_cutting : bool
        With 8-connectivity, whether a diagonal move may pass a blocked orthogonal neighbour
        (SPEC 1.2). Default ``False``: both orthogonal neighbours must be free.
    """

    def __init__(
        self,
        blocked: np.ndarray,
        name: str = "grid",
        *,
        connectivity: int = 8,
        corner_cutting: bool = False,
    ) -> None:
        arr = np.array(blocked, dtype=bool, copy=True)
        if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
            raise InputError(f"map {name!r}: expected a non-empty 2-D grid, got shape {arr.shape}")
        if connectivity not in (4, 8):
            raise InputError(f"connectivity must be 4 or 8, got {connectivity!r}")
        arr.setflags(write=False)
        self.blocked: np.ndarray = arr
        self.name = str(name)
        self.connectivity = int(connectivity)
        self.corner_cutting = bool(corner_cutting)
        self._neighbors: np.ndarray | None = None

    # ------------------------------------------------------------------ basic properties
    @property
    def height(self) -> int:
        """Number of rows."""
        return int(self.blocked.shape[0])

    @property
    def width(self) -> int:
        """Number of columns."""
        return int(self.blocked.shape[1])

    @property
    def n_cells(self) -> int:
        """Number of cells, ``width * height``."""
        return self.width * self.height

    @property
    def n_free(self) -> int:
        """Number of free cells."""
        return int(self.n_cells - np.count_nonzero(self.blocked))

    def __repr__(self) -> str:
        return (
            f"GridMap({self.name!r}, {self.width}x{self.height}, free={self.n_free}, "
            f"connectivity={self.connectivity}, corner_cutting={self.corner_cutting})"
        )

    def with_moves(
        self, *, connectivity: int | None = None, corner_cutting: bool | None = None
    ) -> GridMap:
        """The same occupancy under another move model."""
        return GridMap(
            self.blocked,
            self.name,
            connectivity=self.connectivity if connectivity is None else connectivity,
            corner_cutting=self.corner_cutting if corner_cutting is None else corner_cutting,
        )

    def with_blocked(self, cells: Iterable[Cell], name: str | None = None) -> GridMap:
        """A copy with extra cells blocked (temporary obstacles); cells off the map are ignored."""
        arr = self.blocked.copy()
        for x, y in cells:
            if self.in_bounds(x, y):
                arr[y, x] = True
        return GridMap(
            arr,
            self.name if name is None else name,
            connectivity=self.connectivity,
            corner_cutting=self.corner_cutting,
        )

    # ------------------------------------------------------------------ cells
    def in_bounds(self, x: int, y: int) -> bool:
        """Whether ``(x, y)`` lies on the map."""
        return 0 <= x < self.width and 0 <= y < self.height

    def is_free(self, x: int, y: int) -> bool:
        """Whether ``(x, y)`` is on the map and not an obstacle."""
        return self.in_bounds(x, y) and not bool(self.blocked[y, x])

    def index(self, x: int, y: int) -> int:
        """Flat cell index ``y * width + x`` used by the compiled kernels."""
        return y * self.width + x

    def cell(self, index: int) -> Cell:
        """Inverse of :meth:`index`."""
        return int(index % self.width), int(index // self.width)

    def check_cell(self, cell: Sequence[int], what: str = "cell") -> Cell:
        """Validate a user-given cell: on the map and free, else :class:`InputError`."""
        try:
            if len(cell) != 2:
                raise ValueError
            x, y = (operator.index(cell[0]), operator.index(cell[1]))
        except (TypeError, ValueError, IndexError):
            raise InputError(f"{what} must be two integers x,y, got {cell!r}") from None
        if not self.in_bounds(x, y):
            raise InputError(
                f"{what} ({x}, {y}) is outside the {self.width}x{self.height} map {self.name!r}"
            )
        if self.blocked[y, x]:
            raise InputError(f"{what} ({x}, {y}) is on an obstacle of map {self.name!r}")
        return x, y

    # ------------------------------------------------------------------ paper numbering (Eq. 1)
    @overload
    def serial(self, x: Sequence[int], y: None = None) -> int: ...

    @overload
    def serial(self, x: int, y: int) -> int: ...

    def serial(self, x: int | Sequence[int], y: int | None = None) -> int:
        """Paper serial number ``m`` of cell ``(x, y)``: left to right, top to bottom, from 1.

        Takes the cell as ``serial(x, y)`` or as one tuple, ``serial((x, y))``.
        """
        cell: Any = x if y is None else (x, y)
        try:
            cx, cy = (operator.index(v) for v in cell)
        except (TypeError, ValueError):
            got = repr(x) if y is None else f"{x!r}, {y!r}"
            raise InputError(f"serial() takes x, y or one (x, y) cell, got {got}") from None
        return cy * self.width + cx + 1

    def from_serial(self, m: int) -> Cell:
        """Cell ``(x, y)`` of serial number ``m`` (1-based)."""
        if not 1 <= m <= self.n_cells:
            raise InputError(f"serial number {m} outside 1..{self.n_cells}")
        return (m - 1) % self.width, (m - 1) // self.width

    def to_paper(self, x: int, y: int) -> Cell:
        """Paper coordinates of ``(x, y)`` (Eq. 1 corrected): 1-based, x right, y up."""
        return x + 1, self.height - y

    def from_paper(self, px: int, py: int) -> Cell:
        """Cell ``(x, y)`` of paper coordinates ``(px, py)`` (inverse of :meth:`to_paper`)."""
        return px - 1, self.height - py

    @staticmethod
    def paper_from_serial(m: int, n: int) -> Cell:
        """Eq. 1 as corrected in SPEC 1.1: ``x = mod(m-1, N) + 1``, ``y = N - floor((m-1)/N)``."""
        return (m - 1) % n + 1, n - (m - 1) // n

    # ------------------------------------------------------------------ moves
    def directions(self) -> tuple[int, ...]:
        """Direction indices allowed by the connectivity."""
        return tuple(range(8)) if self.connectivity == 8 else (0, 2, 4, 6)

    def move_legal(self, a: Cell, b: Cell) -> bool:
        """Whether one step from ``a`` to ``b`` is legal under this move model."""
        dx, dy = b[0] - a[0], b[1] - a[1]
        d = direction_index(dx, dy)
        if d < 0 or d not in self.directions():
            return False
        if not (self.is_free(*a) and self.is_free(*b)):
            return False
        if dx != 0 and dy != 0 and not self.corner_cutting:
            return self.is_free(a[0] + dx, a[1]) and self.is_free(a[0], a[1] + dy)
        return True

    def neighbors(self, x: int, y: int) -> list[tuple[int, int, float]]:
        """Legal successors of ``(x, y)`` as ``(x', y', cost)``."""
        out = []
        for d in self.directions():
            dx, dy = DIRECTIONS[d]
            if self.move_legal((x, y), (x + dx, y + dy)):
                out.append((x + dx, y + dy, float(DIR_COSTS[d])))
        return out

    def neighbor_table(self) -> np.ndarray:
        """Compiled-kernel view of the move model.

        Returns
        -------
        ndarray of int32, shape (n_cells, 8)
            ``table[i, d]`` is the flat index of the cell reached from cell ``i`` by direction
            ``d`` (see :data:`DIRECTIONS`), or ``-1`` where the move is illegal (blocked source or
            target, off the map, corner cut, or not allowed by the connectivity).
        """
        if self._neighbors is None:
            h, w = self.height, self.width
            free = ~self.blocked
            pad = np.zeros((h + 2, w + 2), dtype=bool)
            pad[1:-1, 1:-1] = free
            idx = np.arange(h * w, dtype=np.int32).reshape(h, w)
            table = np.full((h, w, 8), -1, dtype=np.int32)
            for d in self.directions():
                dx, dy = DIRECTIONS[d]
                ok = free & pad[1 + dy : h + 1 + dy, 1 + dx : w + 1 + dx]
                if dx != 0 and dy != 0 and not self.corner_cutting:
                    ok &= pad[1 : h + 1, 1 + dx : w + 1 + dx] & pad[1 + dy : h + 1 + dy, 1 : w + 1]
                target = idx + dy * w + dx
                table[:, :, d] = np.where(ok, target, -1)
            self._neighbors = table.reshape(h * w, 8)
            self._neighbors.setflags(write=False)
        return self._neighbors
