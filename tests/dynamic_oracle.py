"""Independent oracles for the dynamic-obstacle tests (written from the issue's rules, not the code).

* :func:`obstacle_positions` recomputes each obstacle's cell per step from the scenario rules.
* :func:`conflict` is the vertex / swap / diagonal-crossing test of SPEC 7.2.
* :func:`arrival_exists` is a space-time breadth-first search with full knowledge of the obstacles'
  motion: is there a collision-free way (moves or waits) from start to goal within T steps?
  :func:`earliest_arrival` gives the fewest steps of such a way.
"""

from __future__ import annotations

import numpy as np

KING = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]


def free(blocked: np.ndarray, x: int, y: int) -> bool:
    h, w = blocked.shape
    return 0 <= x < w and 0 <= y < h and not blocked[y, x]


def legal(blocked, a, b, eight=True, corner_cutting=False) -> bool:
    dx, dy = b[0] - a[0], b[1] - a[1]
    if max(abs(dx), abs(dy)) > 1 or (dx == 0 and dy == 0):
        return False
    if not (free(blocked, *a) and free(blocked, *b)):
        return False
    if dx and dy:
        if not eight:
            return False
        if not corner_cutting:
            return free(blocked, a[0] + dx, a[1]) and free(blocked, a[0], a[1] + dy)
    return True


def obstacle_positions(blocked: np.ndarray, ob: dict, T: int) -> list:
    """Cell of one obstacle (scenario dict) at t = 0..T, None when absent (issue 4 rules)."""
    out = [None] * (T + 1)
    appear = ob.get("appear", 0)
    if "waypoints" in ob:
        for k, c in enumerate(ob["waypoints"]):
            if appear + k <= T:
                out[appear + k] = tuple(c)
        return out
    x, y = ob["start"]
    vx, vy = ob["velocity"]
    stopped = (vx, vy) == (0, 0)
    for t in range(appear, T + 1):
        out[t] = (x, y)
        if not stopped:
            nx, ny = x + vx, y + vy
            ok = free(blocked, nx, ny)
            if ok and vx and vy:
                ok = free(blocked, x + vx, y) and free(blocked, x, y + vy)
            if ok:
                x, y = nx, ny
            else:
                stopped = True
    return out


def conflict(a0, a1, o0, o1) -> bool:
    """Vertex, swap or diagonal crossing between AGV a0->a1 and obstacle o0->o1."""
    if o1 is None:
        return False
    if tuple(a1) == tuple(o1):
        return True
    if o0 is None:
        return False
    a0, a1, o0, o1 = map(tuple, (a0, a1, o0, o1))
    if a0 == a1 or o0 == o1:
        return False
    if a0 == o1 and a1 == o0:
        return True
    diag_a = a0[0] != a1[0] and a0[1] != a1[1]
    diag_o = o0[0] != o1[0] and o0[1] != o1[1]
    return (diag_a and diag_o and a0[0] + a1[0] == o0[0] + o1[0]
            and a0[1] + a1[1] == o0[1] + o1[1])


def arrival_exists(blocked, start, goal, tracks: list[list], T: int, eight=True,
                   corner_cutting=False) -> bool:
    """Space-time BFS (layers t = 0..T) with full knowledge of the obstacle tracks."""
    return earliest_arrival(blocked, start, goal, tracks, T, eight, corner_cutting) is not None


def earliest_arrival(blocked, start, goal, tracks: list[list], T: int, eight=True,
                     corner_cutting=False) -> int | None:
    """The fewest steps of a collision-free arrival within T steps (same space-time search as
    :func:`arrival_exists`, stopping at the first layer that holds the goal); None if none."""
    start, goal = tuple(start), tuple(goal)
    if any(tr[0] == start for tr in tracks):
        return None
    layer = {start}
    for t in range(T + 1):
        if goal in layer:
            return t
        if t == T:
            return None
        nxt = set()
        for a in layer:
            for dx, dy in KING:
                b = (a[0] + dx, a[1] + dy)
                if b in nxt or (b != a and not legal(blocked, a, b, eight, corner_cutting)):
                    continue
                if any(conflict(a, b, tr[t], tr[t + 1]) for tr in tracks):
                    continue
                nxt.add(b)
        layer = nxt
        if not layer:
            return None
    return None  # pragma: no cover - the loop returns at t == T
