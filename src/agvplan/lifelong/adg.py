"""Execution of planned paths under delays through an action dependency graph (ADG).

Each agent's planned path is cut into *visits* (its successive distinct cells, with their planned
arrival steps). Every cell keeps the order in which the plan visits it; an agent may enter a cell
only once the agent planned just before it there has left it (or leaves it in the same step:
following is allowed, a cycle of agents moving round together too, a swap never). This is the rule
of ``agvplan fleet --local order`` and of the ADG of Hönig et al. (*Persistent and robust
execution of MAPF schedules in warehouses*, RA-L 2019): from a conflict-free plan it never
collides and never deadlocks, whatever the delays, because the earliest pending planned move is
always allowed.

``switchable``: when the agent ahead of ``j`` in a cell's order has not reached that cell yet and
is delayed now (or is more than one move away from it), ``j`` may pass first if swapping the two
visits -- and those of the stretch of road where ``j`` follows right behind it -- keeps the
dependency graph acyclic (a depth-first search from each moved-back visit must not reach the
departure of the visit moved before it), as
in switchable ADGs (Berndt et al., 2020) and bidirectional temporal plan graphs (BTPG, Su et al.,
2024). Swaps only between neighbours in a cell's order, so every cell's order stays a total one
and the never-collide, never-deadlock argument still holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agvplan.errors import InputError

__all__ = ["AdgExecutor", "AdgResult", "execute_adg"]

Visit = tuple[int, int]  # (agent, index of the visit in its path)


@dataclass
class AdgResult:
    """Outcome of one execution."""

    tracks: list[list[int]]  # cell of every agent at every executed step
    finish: list[int]  # step at which each agent reached its last visit
    planned_finish: list[int]
    collisions: int = 0
    deadlocks: int = 0
    switches: int = 0
    steps: int = 0
    total_delay: int = field(default=0)


def _visits(path: list[int]) -> tuple[list[int], list[int]]:
    cells, arrive = [path[0]], [0]
    for t, c in enumerate(path[1:], start=1):
        if c != cells[-1]:
            cells.append(c)
            arrive.append(t)
    return cells, arrive


class _Graph:
    """Per-cell visit orders with neighbour links."""

    def __init__(self, visits: list[list[int]], arrive: list[list[int]]) -> None:
        self.visits = visits
        order: dict[int, list[tuple[int, int, int]]] = {}
        for a, cells in enumerate(visits):
            for k, c in enumerate(cells):
                order.setdefault(c, []).append((arrive[a][k], a, k))
        self.order: dict[int, list[Visit]] = {}
        self.rank: dict[Visit, int] = {}
        for c, lst in order.items():
            lst.sort()
            self.order[c] = [(a, k) for _, a, k in lst]
            for r, v in enumerate(self.order[c]):
                self.rank[v] = r

    def pred(self, v: Visit) -> Visit | None:
        """The visit before ``v`` in its cell's order."""
        r = self.rank[v]
        return self.order[self.visits[v[0]][v[1]]][r - 1] if r else None

    def succ(self, v: Visit) -> Visit | None:
        """The visit after ``v`` in its cell's order."""
        lst = self.order[self.visits[v[0]][v[1]]]
        r = self.rank[v]
        return lst[r + 1] if r + 1 < len(lst) else None

    def swap(self, first: Visit, second: Visit) -> None:
        """Exchange two neighbouring visits of one cell."""
        c = self.visits[first[0]][first[1]]
        r1, r2 = self.rank[first], self.rank[second]
        lst = self.order[c]
        lst[r1], lst[r2] = second, first
        self.rank[first], self.rank[second] = r2, r1

    def reaches(self, src: Visit, target: Visit, idx: list[int]) -> bool:
        """Whether visit ``src`` must happen before ``target`` (pending visits only)."""
        seen = {src}
        stack = [src]
        while stack:
            a, k = stack.pop()
            if (a, k) == target:
                return True
            nxt: list[Visit] = []
            if k + 1 < len(self.visits[a]):
                nxt.append((a, k + 1))
            if k > 0:  # arriving at k is leaving k - 1: its next visitor may then enter
                s = self.succ((a, k - 1))
                if s is not None:
                    nxt.append(s)
            for v in nxt:
                if v not in seen and v[1] > idx[v[0]] - 1:
                    seen.add(v)
                    stack.append(v)
        return False


def _movers(g: _Graph, idx: list[int], delayed: np.ndarray) -> set[int]:
    """Greatest set of agents that may advance together this step."""
    n = len(idx)
    cand = {a for a in range(n) if not delayed[a] and idx[a] + 1 < len(g.visits[a])}
    changed = True
    while changed:
        changed = False
        for a in list(cand):
            p = g.pred((a, idx[a] + 1))
            if p is None or idx[p[0]] > p[1]:
                continue
            b = p[0]
            ok = b != a and b in cand and idx[b] == p[1]
            if ok and idx[b] + 1 < len(g.visits[b]) and g.visits[b][idx[b] + 1] == g.visits[a][idx[a]]:
                ok = False  # a swap: never
            if not ok:
                cand.discard(a)
                changed = True
    return cand


def _chain(g: _Graph, p: Visit, vj: Visit) -> list[tuple[Visit, Visit]]:
    """The run of cells where ``vj``'s agent follows ``p``'s agent right behind it, from the
    pair ``(p, vj)`` on (one pair: a crossing; several: a shared stretch of road)."""
    i, ki = p
    j, kj = vj
    pairs = [(p, vj)]
    seen = {g.visits[j][kj]}
    m = 1
    while kj + m + 1 < len(g.visits[j]) and ki + m < len(g.visits[i]):
        if g.pred((j, kj + m)) != (i, ki + m) or g.visits[j][kj + m] in seen:
            break
        seen.add(g.visits[j][kj + m])
        pairs.append(((i, ki + m), (j, kj + m)))
        m += 1
    return pairs


def _try_switches(g: _Graph, idx: list[int], delayed: np.ndarray) -> int:
    count = 0
    for j in range(len(idx)):
        if delayed[j] or idx[j] + 1 >= len(g.visits[j]):
            continue
        vj = (j, idx[j] + 1)
        p = g.pred(vj)
        if p is None or idx[p[0]] >= p[1]:
            continue  # nobody ahead, or the one ahead is there already
        if not delayed[p[0]] and idx[p[0]] + 1 == p[1]:
            continue  # the one ahead is next to the cell and free to come: keep the order
        if vj[1] + 1 >= len(g.visits[j]):
            continue  # j would park there for good
        for pairs in (_chain(g, p, vj), [(p, vj)]):
            for a, b in pairs:
                g.swap(a, b)
            if any(g.reaches(a, (b[0], b[1] + 1), idx) for a, b in pairs):
                for a, b in reversed(pairs):
                    g.swap(b, a)
            else:
                count += 1
                break
    return count


class AdgExecutor:
    """Step-by-step execution of one set of planned paths through their ADG.

    ``step(held)`` advances every agent that may move (``held[a]``: agent ``a`` cannot move this
    step, e.g. delayed or turning) and returns them; ``cell(a)`` and ``next_cell(a)`` tell where
    an agent is and where its plan goes next (``-1``: plan done)."""

    def __init__(self, paths: list[list[int]], switchable: bool = False) -> None:
        if not paths:
            raise InputError("no paths to execute")
        vis, arr = zip(*(_visits(list(p)) for p in paths), strict=True)
        self.g = _Graph(list(vis), list(arr))
        self.arrive = list(arr)
        self.idx = [0] * len(paths)
        self.switchable = switchable
        self.switches = 0

    def cell(self, a: int) -> int:
        """Agent ``a``'s current cell."""
        return self.g.visits[a][self.idx[a]]

    def next_cell(self, a: int) -> int:
        """The next cell of ``a``'s plan, ``-1`` when it is done."""
        k = self.idx[a] + 1
        return self.g.visits[a][k] if k < len(self.g.visits[a]) else -1

    def done(self) -> bool:
        """Whether every agent has reached the end of its plan."""
        return all(k == len(v) - 1 for k, v in zip(self.idx, self.g.visits, strict=True))

    def step(self, held: np.ndarray) -> list[int]:
        """Advance one step; returns the agents that moved."""
        if self.switchable:
            self.switches += _try_switches(self.g, self.idx, held)
        move = sorted(_movers(self.g, self.idx, held))
        for a in move:
            self.idx[a] += 1
        return move


def execute_adg(paths: list[list[int]], delayed_at: np.ndarray, switchable: bool = False,
                max_steps: int | None = None) -> AdgResult:
    """Execute ``paths`` (each agent's planned cells, one per step) with ``delayed_at[t, a]``
    telling whether agent ``a`` is held up at step ``t`` (steps past the array: no delay)."""
    ex = AdgExecutor(paths, switchable)
    n = len(paths)
    g = ex.g
    tracks = [[ex.cell(a)] for a in range(n)]
    finish = [0 if len(g.visits[a]) == 1 else -1 for a in range(n)]
    planned = [ex.arrive[a][-1] for a in range(n)]
    res = AdgResult(tracks, finish, planned)
    limit = max_steps if max_steps is not None else 4 * max(len(p) for p in paths) + 10 * n + 100
    none = np.zeros(n, dtype=bool)
    t = 0
    while any(f < 0 for f in finish) and t < limit:
        d = delayed_at[t] if t < delayed_at.shape[0] else none
        move = ex.step(d)
        if not move and not d.any():
            res.deadlocks += 1
            break
        for a in move:
            if ex.idx[a] == len(g.visits[a]) - 1:
                finish[a] = t + 1
        cells = [ex.cell(a) for a in range(n)]
        res.collisions += len(cells) - len(set(cells))
        for a in range(n):
            tracks[a].append(cells[a])
        t += 1
    res.steps = t
    res.switches = ex.switches
    res.total_delay = sum((f if f >= 0 else t) - p for f, p in zip(finish, planned, strict=True))
    return res
