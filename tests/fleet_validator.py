"""Independent schedule validator for the fleet tests (written from SPEC 1.2 and 8.2 only).

It does not import anything from ``agvplan``: a map is a plain boolean array ``blocked[y, x]``,
a schedule is a list of agents ``{"start", "goal", "path", ["goals", "arrivals"]}`` with
``path[t]`` the cell ``(x, y)`` at step ``t``; after its last entry an AGV stays at its goal.

Checked: start and goal, every step a wait or a legal move (on the map, no obstacle, the
connectivity, no corner cutting unless allowed), and pairwise conflicts:

* node: two AGVs in one cell at times ``t1, t2`` with ``|t1 - t2| <= margin``;
* swap: ``a: u -> v`` and ``b: v -> u`` in the same step;
* crossing: two diagonal moves through the same 2x2 block in the same step.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np

Cell = tuple[int, int]


def _free(blocked: np.ndarray, c: Cell) -> bool:
    x, y = c
    return 0 <= y < blocked.shape[0] and 0 <= x < blocked.shape[1] and not blocked[y, x]


def legal_step(blocked: np.ndarray, a: Cell, b: Cell, connectivity: int, corner_cutting=False):
    """Whether ``a -> b`` is a wait or a legal move."""
    if not (_free(blocked, a) and _free(blocked, b)):
        return False
    dx, dy = b[0] - a[0], b[1] - a[1]
    if dx == 0 and dy == 0:
        return True
    if abs(dx) > 1 or abs(dy) > 1:
        return False
    if dx != 0 and dy != 0:
        if connectivity == 4:
            return False
        if not corner_cutting:
            return _free(blocked, (a[0] + dx, a[1])) and _free(blocked, (a[0], a[1] + dy))
    return True


def validate(
    blocked: np.ndarray,
    agents: Sequence[dict],
    *,
    connectivity: int = 8,
    corner_cutting: bool = False,
    margin: int = 0,
    services: Sequence[Sequence[int]] | None = None,
) -> list[str]:
    """All violations found (empty list = valid). Agents with an empty path are skipped."""
    errors: list[str] = []
    live = []
    for i, ag in enumerate(agents):
        path = [tuple(c) for c in ag["path"]]
        if not path:
            continue
        live.append((i, path))
        if path[0] != tuple(ag["start"]):
            errors.append(f"agent {i}: path starts at {path[0]}, start is {ag['start']}")
        if path[-1] != tuple(ag["goal"]):
            errors.append(f"agent {i}: path ends at {path[-1]}, goal is {ag['goal']}")
        for t in range(len(path) - 1):
            if not legal_step(blocked, path[t], path[t + 1], connectivity, corner_cutting):
                errors.append(f"agent {i}: illegal step {path[t]} -> {path[t + 1]} at t={t}")
        if not _free(blocked, path[0]):
            errors.append(f"agent {i}: starts on an obstacle")
        if "goals" in ag:
            arr = ag["arrivals"]
            if len(arr) != len(ag["goals"]) or list(arr) != sorted(arr):
                errors.append(f"agent {i}: arrivals {arr} do not match goals")
            for k, (g, t) in enumerate(zip(ag["goals"], arr, strict=False)):
                if t >= len(path) or path[t] != tuple(g):
                    errors.append(f"agent {i}: not at goal {k} {g} at its arrival {t}")
                elif services is not None and k < len(ag["goals"]) - 1:
                    s = services[i][k]
                    if any(path[min(t + d, len(path) - 1)] != tuple(g) for d in range(s + 1)):
                        errors.append(f"agent {i}: leaves goal {k} before its service {s}")
    horizon = max((len(p) for _, p in live), default=0) + margin + 2

    def at(p, t):
        return p[t] if t < len(p) else p[-1]

    occ: dict[tuple[Cell, int], list[int]] = defaultdict(list)
    for i, p in live:
        for t in range(horizon):
            occ[(at(p, t), t)].append(i)
    for (cell, t), ids in occ.items():
        if len(ids) > 1:
            errors.append(f"node conflict at {cell} t={t}: agents {ids}")
        for dt in range(1, margin + 1):
            for j in occ.get((cell, t + dt), []):
                for i in ids:
                    if i != j:
                        errors.append(f"margin conflict at {cell}: {i}@{t}, {j}@{t + dt}")
    moves: dict[tuple[Cell, Cell, int], int] = {}
    for i, p in live:
        for t in range(horizon):
            u, v = at(p, t), at(p, t + 1)
            if u != v:
                moves[(u, v, t)] = i
    for (u, v, t), i in moves.items():
        j = moves.get((v, u, t))
        if j is not None and i < j:
            errors.append(f"swap conflict {u}<->{v} at t={t}: agents {i}, {j}")
        if u[0] != v[0] and u[1] != v[1]:
            p1, p2 = (v[0], u[1]), (u[0], v[1])
            for j in (moves.get((p1, p2, t)), moves.get((p2, p1, t))):
                if j is not None and i < j:
                    errors.append(f"crossing conflict at {u}->{v} t={t}: agents {i}, {j}")
    return errors


def step_distance(blocked: np.ndarray, start: Cell, goal: Cell, connectivity: int) -> int:
    """Fewest steps from ``start`` to ``goal`` (plain BFS; -1 if unreachable)."""
    from collections import deque

    h, w = blocked.shape
    dist = {start: 0}
    q = deque([start])
    while q:
        c = q.popleft()
        if c == goal:
            return dist[c]
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                n = (c[0] + dx, c[1] + dy)
                if n != c and n not in dist and legal_step(blocked, c, n, connectivity):
                    dist[n] = dist[c] + 1
                    q.append(n)
    return -1
