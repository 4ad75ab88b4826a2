"""Independent reference implementations used only by the tests.

Everything here is written from the definitions in SPEC 1.2 and 9, in plain Python, and does NOT
use ``agvplan.grid``'s move logic or ``agvplan.metrics``: a Dijkstra under the same move model, a
path validator, and length / turn / turning-angle counters. The tests compare the library's
answers against these (and against the MovingAI ``.scen`` optima and hand-computed cases).

Grids here are plain boolean numpy arrays ``blocked[y, x]`` (True = obstacle); cells are
``(x, y)`` with ``x`` the column and ``y`` the row from the top, both 0-based.
"""

from __future__ import annotations

import heapq
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

SQRT2 = math.sqrt(2.0)

Cell = tuple[int, int]


# ---------------------------------------------------------------------------------- shared data
def shared_data_dir() -> Path | None:
    """The shared benchmark folder (``/work/shared/data``), or ``None`` when it is absent.

    Looked up next to the checkout (``<tests>/../../shared/data``), then in the environment
    variable ``AGVPLAN_SHARED_DATA``.
    """
    here = Path(__file__).resolve().parents[2] / "shared" / "data"
    if here.is_dir():
        return here
    env = os.environ.get("AGVPLAN_SHARED_DATA")
    if env and Path(env).is_dir():
        return Path(env)
    return None


def require_shared(*parts: str) -> Path:
    """Path inside the shared data folder; skips the calling test when it does not exist."""
    root = shared_data_dir()
    if root is None:
        pytest.skip("shared data folder not found (../shared/data or $AGVPLAN_SHARED_DATA)")
    p = root.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data {p} is absent")
    return p


def read_01_matrix(path: Path) -> np.ndarray:
    """Plain reader of a whitespace-separated 0/1 matrix (line 1 = top row)."""
    rows = []
    for line in Path(path).read_text().splitlines():
        tokens = line.split()
        if tokens:
            rows.append([int(t) for t in tokens])
    return np.array(rows, dtype=int) == 1


def read_movingai(path: Path) -> np.ndarray:
    """Plain reader of a MovingAI ``.map`` (``.``, ``G``, ``S`` free; everything else blocked)."""
    lines = Path(path).read_text().splitlines()
    h = int(lines[1].split()[1])
    w = int(lines[2].split()[1])
    assert lines[3].strip() == "map"
    body = lines[4 : 4 + h]
    return np.array([[ch not in ".GS" for ch in row[:w]] for row in body], dtype=bool)


# ---------------------------------------------------------------------------------- move model
def free(blocked: np.ndarray, x: int, y: int) -> bool:
    """On the map and not an obstacle."""
    h, w = blocked.shape
    return 0 <= x < w and 0 <= y < h and not blocked[y, x]


def step_legal(
    blocked: np.ndarray, a: Cell, b: Cell, connectivity: int = 8, corner_cutting: bool = False
) -> bool:
    """SPEC 1.2: one step a -> b between free cells; a diagonal needs both orthogonal neighbours
    free unless corner cutting is allowed; 4-connectivity forbids diagonals."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    if max(abs(dx), abs(dy)) != 1:
        return False
    if not (free(blocked, *a) and free(blocked, *b)):
        return False
    diagonal = dx != 0 and dy != 0
    if diagonal and connectivity == 4:
        return False
    if diagonal and not corner_cutting:
        return free(blocked, a[0] + dx, a[1]) and free(blocked, a[0], a[1] + dy)
    return True


def step_cost(a: Cell, b: Cell) -> float:
    """1 for an orthogonal step, sqrt(2) for a diagonal one."""
    return SQRT2 if (a[0] != b[0] and a[1] != b[1]) else 1.0


def successors(blocked: np.ndarray, c: Cell, connectivity: int, corner_cutting: bool):
    """Legal successors of ``c`` with their step costs."""
    x, y = c
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            b = (x + dx, y + dy)
            if step_legal(blocked, c, b, connectivity, corner_cutting):
                yield b, step_cost(c, b)


def dijkstra(
    blocked: np.ndarray,
    source: Cell,
    target: Cell | None = None,
    connectivity: int = 8,
    corner_cutting: bool = False,
) -> dict[Cell, float]:
    """Plain Dijkstra from ``source``; distances of every settled cell (stops at ``target``).

    Floating-point sums; compare results with a tolerance (1e-9 is ample on these maps).
    """
    dist: dict[Cell, float] = {}
    best: dict[Cell, float] = {source: 0.0}
    heap: list[tuple[float, Cell]] = [(0.0, source)]
    while heap:
        d, c = heapq.heappop(heap)
        if c in dist:
            continue
        dist[c] = d
        if c == target:
            break
        for b, cost in successors(blocked, c, connectivity, corner_cutting):
            nd = d + cost
            if b not in dist and nd < best.get(b, math.inf) - 1e-12:
                best[b] = nd
                heapq.heappush(heap, (nd, b))
    return dist


def shortest(
    blocked: np.ndarray,
    start: Cell,
    goal: Cell,
    connectivity: int = 8,
    corner_cutting: bool = False,
) -> float:
    """Optimal length from ``start`` to ``goal`` (``inf`` when unreachable)."""
    return dijkstra(blocked, start, goal, connectivity, corner_cutting).get(goal, math.inf)


# ---------------------------------------------------------------------------------- path metrics
def length(path: Sequence[Cell]) -> float:
    """SPEC 9: sum of step costs (counts steps by kind, then sums once)."""
    n_orth = n_diag = 0
    for a, b in zip(path, path[1:], strict=False):
        if a[0] != b[0] and a[1] != b[1]:
            n_diag += 1
        else:
            n_orth += 1
    return n_orth + n_diag * SQRT2


def moves(path: Sequence[Cell]) -> list[Cell]:
    """The unit move vectors of a path."""
    return [(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:], strict=False)]


def turns(path: Sequence[Cell]) -> int:
    """SPEC 9: interior nodes where the incoming and outgoing move vectors differ."""
    m = moves(path)
    return sum(1 for u, v in zip(m, m[1:], strict=False) if u != v)


def turning_angle(path: Sequence[Cell]) -> float:
    """SPEC 9: total absolute turning angle in degrees, from the cross and dot products of the
    consecutive moves (``atan2(|u x v|, u . v)`` is exact for parallel moves)."""
    total = 0.0
    m = moves(path)
    for u, v in zip(m, m[1:], strict=False):
        cross = u[0] * v[1] - u[1] * v[0]
        dot = u[0] * v[0] + u[1] * v[1]
        total += math.degrees(math.atan2(abs(cross), dot))
    return total


def path_problems(
    blocked: np.ndarray,
    path: Sequence[Sequence[int]],
    start: Cell,
    goal: Cell,
    connectivity: int = 8,
    corner_cutting: bool = False,
    simple: bool = True,
) -> list[str]:
    """Everything wrong with ``path`` as a start-to-goal path (empty list = valid)."""
    problems = []
    p = [(int(c[0]), int(c[1])) for c in path]
    if not p:
        return ["empty path"]
    if p[0] != tuple(start):
        problems.append(f"starts at {p[0]}, not at {start}")
    if p[-1] != tuple(goal):
        problems.append(f"ends at {p[-1]}, not at {goal}")
    for c in p:
        if not free(blocked, *c):
            problems.append(f"cell {c} is blocked or off the map")
    for a, b in zip(p, p[1:], strict=False):
        if not step_legal(blocked, a, b, connectivity, corner_cutting):
            problems.append(f"illegal move {a} -> {b}")
    if simple and len(set(p)) != len(p):
        problems.append("path revisits a cell")
    return problems


def assert_valid_path(
    blocked, path, start, goal, connectivity=8, corner_cutting=False, simple=True
) -> None:
    """Raise AssertionError listing the first problems of an invalid path."""
    problems = path_problems(blocked, path, start, goal, connectivity, corner_cutting, simple)
    assert not problems, "; ".join(problems[:5])


# ---------------------------------------------------------------------------------- histories
def i_conv(best_so_far: Sequence[float | None], tol: float = 1e-9) -> int | None:
    """SPEC 9: I_conv = min{I : L_bsf(I) = L_bsf(I_max)}, 1-based."""
    if not best_so_far or best_so_far[-1] is None:
        return None
    final = best_so_far[-1]
    return next(i + 1 for i, v in enumerate(best_so_far) if v is not None and abs(v - final) <= tol)


def i_stab(
    iteration_best: Sequence[float | None], best_so_far: Sequence[float | None], tol: float = 1e-9
) -> int | None:
    """SPEC 9: I_stab = min{I : L_it(I') = L_bsf(I_max) for all I' >= I}, 1-based (or None)."""
    if not best_so_far or best_so_far[-1] is None:
        return None
    final = best_so_far[-1]
    ok = [v is not None and abs(v - final) <= tol for v in iteration_best]
    for i in range(len(ok)):
        if all(ok[i:]):
            return i + 1
    return None


# ---------------------------------------------------------------------------------- random maps
def random_blocked(rng: np.random.Generator, width: int, height: int, density: float) -> np.ndarray:
    """A random occupancy grid."""
    return rng.random((height, width)) < density


def free_cells(blocked: np.ndarray) -> list[Cell]:
    """All free cells as (x, y)."""
    ys, xs = np.nonzero(~blocked)
    return [(int(x), int(y)) for x, y in zip(xs, ys, strict=True)]
