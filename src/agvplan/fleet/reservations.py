"""Reservation table of time windows and the conflict tests on it (SPEC 8.1-8.2).

Every cell keeps a list of reserved *windows* ``[start, end]`` (inclusive time steps, ``end`` may
be :data:`INF` for a parked AGV), each owned by one agent and sorted by ``start``: one window per
visit of an agent to the cell. The list is stored in fixed-capacity numpy arrays so that the
compiled searches (:mod:`agvplan.fleet.sipp`) read it directly.

Conflicts (SPEC 8.2), for a safety margin ``delta`` >= 0:

* **node** (vertex): another agent is in the cell at a time ``t'`` with ``|t - t'| <= delta``;
  ``delta = 0`` allows following, ``delta >= 1`` forbids it;
* **road-section head-on** (swap): ``a: c -> c'`` and ``b: c' -> c`` in the same step;
* **diagonal crossing**: two diagonal moves crossing inside one 2x2 block in the same step.

Reserved directed moves need no table of their own: an agent ``b`` moves ``u -> v`` during the
step ``(t, t + 1)`` exactly when one of its windows at ``u`` ends at ``t`` and one of its windows
at ``v`` starts at ``t + 1``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba as nb
import numpy as np

from agvplan.grid import DIRECTIONS, GridMap

__all__ = ["INF", "Reservations", "flat_windows", "timeline_windows"]

#: "Forever": the end of a parked AGV's window.
INF = 1 << 30

_DX = np.array([d[0] for d in DIRECTIONS], np.int64)
_DY = np.array([d[1] for d in DIRECTIONS], np.int64)


@nb.njit(cache=True)
def window_owner_ending(ws, we, wa, wc, c, t):  # pragma: no cover - compiled
    """Owner of the window at cell ``c`` that ends exactly at ``t`` (-1 if none)."""
    for k in range(wc[c]):
        if we[c, k] == t:
            return wa[c, k]
        if ws[c, k] > t:
            break
    return -1


@nb.njit(cache=True)
def moving_agent(ws, we, wa, wc, u, v, t):  # pragma: no cover - compiled
    """The agent reserved to move ``u -> v`` during step ``(t, t+1)``, or -1."""
    b = window_owner_ending(ws, we, wa, wc, u, t)
    if b < 0:
        return -1
    # the same agent must start a window at v at t+1
    for k in range(wc[v]):
        if ws[v, k] == t + 1 and wa[v, k] == b:
            return b
        if ws[v, k] > t + 1:
            break
    return -1


@nb.njit(cache=True)
def edge_conflict(ws, we, wa, wc, width, c, c2, t):  # pragma: no cover - compiled
    """Type of conflict of the move ``c -> c2`` during step ``(t, t+1)`` with a reserved move.

    Returns 0 (none), 2 (swap / road-section head-on) or 3 (diagonal crossing).
    """
    if moving_agent(ws, we, wa, wc, c2, c, t) >= 0:
        return 2
    x, y = c % width, c // width
    x2, y2 = c2 % width, c2 // width
    if x2 != x and y2 != y:
        u = y * width + x2  # (x + dx, y)
        v = y2 * width + x  # (x, y + dy)
        if moving_agent(ws, we, wa, wc, u, v, t) >= 0 or moving_agent(ws, we, wa, wc, v, u, t) >= 0:
            return 3
    return 0


@nb.njit(cache=True)
def vertex_blocker(ws, we, wa, wc, delta, c, t):  # pragma: no cover - compiled
    """Owner of a window at cell ``c`` within ``delta`` steps of time ``t`` (-1 if none)."""
    for k in range(wc[c]):
        if ws[c, k] - delta > t:
            break
        if we[c, k] + delta >= t:
            return wa[c, k]
    return -1


@nb.njit(cache=True)
def _insert(ws, we, wa, wc, cells, t_in, t_out, agent):  # pragma: no cover - compiled
    for i in range(cells.shape[0]):
        c = cells[i]
        n = wc[c]
        k = n
        while k > 0 and ws[c, k - 1] > t_in[i]:
            ws[c, k] = ws[c, k - 1]
            we[c, k] = we[c, k - 1]
            wa[c, k] = wa[c, k - 1]
            k -= 1
        ws[c, k] = t_in[i]
        we[c, k] = t_out[i]
        wa[c, k] = agent
        wc[c] = n + 1


@nb.njit(cache=True)
def _remove(ws, we, wa, wc, cells, agent):  # pragma: no cover - compiled
    for i in range(cells.shape[0]):
        c = cells[i]
        m = 0
        for k in range(wc[c]):
            if wa[c, k] != agent:
                ws[c, m] = ws[c, k]
                we[c, m] = we[c, k]
                wa[c, m] = wa[c, k]
                m += 1
        for k in range(m, wc[c]):
            wa[c, k] = -1
        wc[c] = m


@nb.njit(cache=True)
def flat_windows(path):  # pragma: no cover - compiled
    """Visits of a timed path of flat cells (``path[t]`` at step t), parked at its end:
    ``(cells, t_in, t_out)`` with consecutive equal cells merged, the last ``t_out`` INF."""
    n = path.shape[0]
    cells = np.empty(n, np.int64)
    t_in = np.empty(n, np.int64)
    t_out = np.empty(n, np.int64)
    m = 0
    for t in range(n):
        if m > 0 and cells[m - 1] == path[t]:
            t_out[m - 1] = t
        else:
            cells[m] = path[t]
            t_in[m] = t
            t_out[m] = t
            m += 1
    t_out[m - 1] = INF
    return cells[:m], t_in[:m], t_out[:m]


@nb.njit(cache=True)
def count_conflicts(ws, we, wa, wc, width, delta, cells, t_in, t_out):  # pragma: no cover
    """Conflicts of a candidate schedule (visits ``cells[i]`` during ``[t_in[i], t_out[i]]``)
    with the reservations: counts of (node, swap, crossing); node counted once per visit."""
    node = 0
    swap = 0
    cross = 0
    for i in range(cells.shape[0]):
        c = cells[i]
        for k in range(wc[c]):
            if ws[c, k] - delta > t_out[i]:
                break
            if we[c, k] + delta >= t_in[i]:
                node += 1
                break
        if i + 1 < cells.shape[0]:
            e = edge_conflict(ws, we, wa, wc, width, c, cells[i + 1], t_out[i])
            if e == 2:
                swap += 1
            elif e == 3:
                cross += 1
    return node, swap, cross


def timeline_windows(grid: GridMap, path: Sequence[tuple[int, int]], park: bool = True):
    """Visits of a timed path (``path[t]`` = cell at step t) as arrays ``(cells, t_in, t_out)``.

    Consecutive equal cells merge into one window; the last window ends at :data:`INF` when the
    AGV parks at its goal.
    """
    cells: list[int] = []
    t_in: list[int] = []
    t_out: list[int] = []
    for t, (x, y) in enumerate(path):
        c = grid.index(x, y)
        if cells and cells[-1] == c:
            t_out[-1] = t
        else:
            cells.append(c)
            t_in.append(t)
            t_out.append(t)
    if park and t_out:
        t_out[-1] = INF
    return (
        np.array(cells, np.int64),
        np.array(t_in, np.int64),
        np.array(t_out, np.int64),
    )


class Reservations:
    """Per-cell time windows of the AGVs planned so far (SPEC 8.1).

    Parameters
    ----------
    grid : GridMap
        The map (only its size and width are used).
    margin : int
        Safety margin ``delta`` (steps) by which every window is widened in the conflict tests.
    capacity : int
        Initial number of windows per cell; grows by doubling.
    """

    def __init__(self, grid: GridMap, margin: int = 0, capacity: int = 8) -> None:
        self.grid = grid
        self.width = grid.width
        self.margin = int(margin)
        n = grid.n_cells
        self.ws = np.zeros((n, capacity), np.int64)
        self.we = np.zeros((n, capacity), np.int64)
        self.wa = np.full((n, capacity), -1, np.int64)
        self.wc = np.zeros(n, np.int64)

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(starts, ends, owners, counts)`` for the compiled kernels."""
        return self.ws, self.we, self.wa, self.wc

    def _grow(self, extra: int) -> None:
        need = int(self.wc.max(initial=0)) + extra
        cap = self.ws.shape[1]
        if need <= cap:
            return
        new = max(2 * cap, need)
        n = self.ws.shape[0]
        for name, fill in (("ws", 0), ("we", 0), ("wa", -1)):
            old = getattr(self, name)
            arr = np.full((n, new), fill, np.int64)
            arr[:, :cap] = old
            setattr(self, name, arr)

    def add(self, agent: int, cells: np.ndarray, t_in: np.ndarray, t_out: np.ndarray) -> None:
        """Reserve the visits ``cells[i]`` during ``[t_in[i], t_out[i]]`` for ``agent``."""
        counts = np.bincount(cells, minlength=1)
        self._grow(int(counts.max(initial=0)))
        _insert(self.ws, self.we, self.wa, self.wc, cells, t_in, t_out, int(agent))

    def add_path(self, agent: int, path: Sequence[tuple[int, int]], park: bool = True) -> None:
        """Reserve a timed path (``path[t]`` = cell at step t), parked at its end if ``park``."""
        self.add(agent, *timeline_windows(self.grid, path, park))

    def add_flat(self, agent: int, path: np.ndarray) -> None:
        """Reserve a timed path of flat cells (``path[t]`` at step t), parked at its end."""
        self.add(agent, *flat_windows(np.ascontiguousarray(path, np.int64)))

    def remove_cells(self, agent: int, cells: np.ndarray) -> None:
        """Drop the windows of ``agent`` at ``cells`` (all the cells it visits: a faster
        :meth:`remove_agent`)."""
        _remove(self.ws, self.we, self.wa, self.wc, np.unique(np.asarray(cells, np.int64)),
                int(agent))

    def remove_agent(self, agent: int) -> None:
        """Drop every window of ``agent``."""
        rows = np.nonzero((self.wa == agent).any(axis=1))[0]
        for c in rows:
            n = int(self.wc[c])
            keep = [k for k in range(n) if self.wa[c, k] != agent]
            for name in ("ws", "we", "wa"):
                arr = getattr(self, name)
                arr[c, : len(keep)] = arr[c, keep]
            self.wa[c, len(keep) :] = -1
            self.wc[c] = len(keep)

    def windows(self, cell: tuple[int, int]) -> list[tuple[int, int, int]]:
        """The windows ``(start, end, agent)`` reserved at ``cell``."""
        c = self.grid.index(*cell)
        return [
            (int(self.ws[c, k]), int(self.we[c, k]), int(self.wa[c, k]))
            for k in range(int(self.wc[c]))
        ]

    def blocker(self, cell: tuple[int, int], t: int) -> int:
        """Agent whose (widened) window covers ``cell`` at time ``t``, or -1."""
        return int(vertex_blocker(*self.arrays, self.margin, self.grid.index(*cell), int(t)))

    def parked_owner(self, cell: int) -> int:
        """Owner of a window at flat cell ``cell`` that lasts forever, or -1."""
        for k in range(int(self.wc[cell])):
            if self.we[cell, k] >= INF:
                return int(self.wa[cell, k])
        return -1

    def conflicts(self, cells: np.ndarray, t_in: np.ndarray, t_out: np.ndarray) -> dict[str, int]:
        """Conflicts by type of a candidate schedule with the reservations."""
        node, swap, cross = count_conflicts(
            *self.arrays, self.width, self.margin, cells, t_in, t_out
        )
        return {"node": int(node), "swap": int(swap), "crossing": int(cross)}
