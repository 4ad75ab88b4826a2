"""Safe-interval path planning (SIPP) on a roadmap with multi-tick moves.

Occupancy model: a vehicle holds a node from the departure of its move into the node until the
arrival of its move out of it (half-open tick intervals ``[enter, leave)``); a move of ``d``
ticks along ``u -> v`` departing at ``t`` thus holds both ``u`` and ``v`` over ``[t, t + d)``,
and with them the edge (any other vehicle on that edge would hold one of its ends, so the node
intervals cover edge and head-on conflicts). Two vehicles never hold one node at overlapping
intervals. A vehicle parks at its final goal for ever (``leave = INF``). Edges that cross in the
plane without a common node are not seen (LIF and openTCS layouts put a node at a crossing).

States are ``(node, safe interval)`` labelled with the earliest arrival (Phillips & Likhachev
2011); a move from ``u`` (interval ``[lo, hi)``, arrival ``a``) into ``v``'s interval
``[lo2, hi2)`` departs at ``t = max(a, lo2)`` and is legal when ``t + d <= hi`` and
``t + d < hi2``.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numba as nb
import numpy as np

from agvplan.roadmap.search import INF_TICKS, TimedGraph

__all__ = ["NodeReservations", "Visit", "sipp_route"]


@dataclass
class Visit:
    """One stay of a vehicle at a node: it arrives at ``arrive`` and departs at ``depart``
    (``None``: it parks there). It holds the node from the departure of the move into it."""

    node: int
    arrive: int
    depart: int | None = None


class NodeReservations:
    """Reserved half-open tick intervals per node, sorted and disjoint per node."""

    def __init__(self, n_nodes: int) -> None:
        self._arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.starts: list[list[int]] = [[] for _ in range(n_nodes)]
        self.ends: list[list[int]] = [[] for _ in range(n_nodes)]
        self.owner: list[list[object]] = [[] for _ in range(n_nodes)]

    def add(self, node: int, start: int, end: int, owner: object) -> None:
        """Reserve ``[start, end)`` of ``node`` (must not overlap a reservation)."""
        self._arrays = None
        i = bisect.bisect_left(self.starts[node], start)
        self.starts[node].insert(i, start)
        self.ends[node].insert(i, end)
        self.owner[node].insert(i, owner)

    def remove_owner(self, owner: object) -> None:
        """Drop every reservation of ``owner``."""
        self._arrays = None
        for n in range(len(self.starts)):
            keep = [i for i, o in enumerate(self.owner[n]) if o != owner]
            if len(keep) != len(self.owner[n]):
                self.starts[n] = [self.starts[n][i] for i in keep]
                self.ends[n] = [self.ends[n][i] for i in keep]
                self.owner[n] = [self.owner[n][i] for i in keep]

    def safe(self, node: int) -> list[tuple[int, int]]:
        """Safe intervals ``[lo, hi)`` of ``node`` in time order (``hi = INF_TICKS``: unbounded)."""
        out, t = [], 0
        for s, e in zip(self.starts[node], self.ends[node], strict=True):
            if s > t:
                out.append((t, s))
            t = max(t, e)
        if t < INF_TICKS:
            out.append((t, INF_TICKS))
        return out

    def safe_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every node's safe intervals for the compiled search: ``(offsets, lo, hi, node)`` with
        the intervals of node ``i`` at ``offsets[i]:offsets[i + 1]`` (kept until a change)."""
        if self._arrays is None:
            lo: list[int] = []
            hi: list[int] = []
            node: list[int] = []
            offsets = [0]
            for i in range(len(self.starts)):
                for a, b in self.safe(i):
                    lo.append(a)
                    hi.append(b)
                    node.append(i)
                offsets.append(len(lo))
            self._arrays = (np.array(offsets, np.int64), np.array(lo, np.int64),
                            np.array(hi, np.int64), np.array(node, np.int64))
        return self._arrays

    def reserve_visits(self, visits: list[Visit], durations: list[int], owner: object, t_from: int = 0,
                       park: bool = True) -> None:
        """Reserve the stays of a vehicle: visit ``k`` holds its node over
        ``[depart_{k-1}, depart_k + durations[k])`` (from ``t_from`` for the first); the last stay
        for ever if ``park``, else until one tick after the arrival (the vehicle leaves the map)."""
        enter = t_from
        for k, v in enumerate(visits):
            if v.depart is None:
                leave = INF_TICKS if park else v.arrive + 1
            else:
                leave = v.depart + durations[k]
            self.add(v.node, enter, leave, owner)
            if v.depart is not None:
                enter = v.depart


@nb.njit(cache=True, inline="always")
def _less(hf, hg, hs, i, j):  # pragma: no cover - compiled
    """Heap order: f, then g, then the state number (node, then interval)."""
    if hf[i] != hf[j]:
        return hf[i] < hf[j]
    if hg[i] != hg[j]:
        return hg[i] < hg[j]
    return hs[i] < hs[j]


@nb.njit(cache=True)
def _heap_swap(hf, hg, hs, i, j):  # pragma: no cover - compiled
    hf[i], hf[j] = hf[j], hf[i]
    hg[i], hg[j] = hg[j], hg[i]
    hs[i], hs[j] = hs[j], hs[i]


@nb.njit(cache=True)
def _sipp_kernel(off, tgt, dur, soff, slo, shi, snode, h, start, t0, goal, service, final,
                 not_before, max_expansions, inf):  # pragma: no cover - compiled
    """SIPP over safe-interval states (module docstring). Returns the goal state (-1: none),
    the parent state, the departure tick and the move ticks of every state."""
    k_states = slo.shape[0]
    best = np.full(k_states, inf, np.int64)
    parent = np.full(k_states, -1, np.int64)
    pdep = np.zeros(k_states, np.int64)
    pdur = np.zeros(k_states, np.int64)
    j0 = -1
    for j in range(soff[start], soff[start + 1]):
        if slo[j] <= t0 < shi[j]:
            j0 = j
            break
    if j0 < 0:
        return -1, parent, pdep, pdur
    cap = 1024
    hf = np.empty(cap, np.int64)
    hg = np.empty(cap, np.int64)
    hs = np.empty(cap, np.int64)
    n = 1
    hf[0], hg[0], hs[0] = t0 + h[start], t0, j0
    best[j0] = t0
    expansions = 0
    while n > 0 and expansions < max_expansions:
        a, st = hg[0], hs[0]
        n -= 1
        hf[0], hg[0], hs[0] = hf[n], hg[n], hs[n]
        i = 0
        while True:  # sift down
            c = 2 * i + 1
            if c >= n:
                break
            if c + 1 < n and _less(hf, hg, hs, c + 1, c):
                c += 1
            if not _less(hf, hg, hs, c, i):
                break
            _heap_swap(hf, hg, hs, i, c)
            i = c
        if best[st] < a:
            continue
        expansions += 1
        u = snode[st]
        hi = shi[st]
        if u == goal:
            if (final and hi == inf) or (not final and max(a, not_before) + service < hi):
                return st, parent, pdep, pdur
        for e in range(off[u], off[u + 1]):
            v = tgt[e]
            d = dur[e]
            if h[v] >= inf:
                continue
            for j2 in range(soff[v], soff[v + 1]):
                t = max(a, slo[j2])
                if t + d > hi:
                    break  # later intervals start later still
                if t + d >= shi[j2]:
                    continue
                arr = t + d
                if arr < best[j2]:
                    best[j2] = arr
                    parent[j2] = st
                    pdep[j2] = t
                    pdur[j2] = d
                    if n == cap:
                        cap *= 2
                        hf = np.concatenate((hf, np.empty(cap - n, np.int64)))
                        hg = np.concatenate((hg, np.empty(cap - n, np.int64)))
                        hs = np.concatenate((hs, np.empty(cap - n, np.int64)))
                    hf[n], hg[n], hs[n] = arr + h[v], arr, j2
                    i = n
                    n += 1
                    while i > 0:  # sift up
                        p = (i - 1) // 2
                        if not _less(hf, hg, hs, i, p):
                            break
                        _heap_swap(hf, hg, hs, i, p)
                        i = p
    return -1, parent, pdep, pdur


def sipp_route(
    graph: TimedGraph,
    res: NodeReservations,
    start: int,
    t0: int,
    goal: int,
    h: np.ndarray | list[int],
    *,
    service: int = 0,
    final: bool = True,
    not_before: int = 0,
    max_expansions: int = 200_000,
) -> tuple[list[Visit], list[int]] | None:
    """Earliest-arrival route ``start -> goal`` leaving ``start`` no earlier than ``t0``.

    Returns the visits (the last one without departure) and the tick durations of the moves
    out of each visit but the last, or ``None`` when no route exists. ``final``: the goal must be
    free for ever after the arrival; else for ``service`` ticks after
    ``max(arrival, not_before)`` (the AGV may wait at its goal until ``not_before``).
    """
    off, tgt, dur = graph.csr()
    soff, slo, shi, snode = res.safe_arrays()
    harr = np.asarray(h, dtype=np.int64)
    st, parent, pdep, pdur = _sipp_kernel(
        off, tgt, dur, soff, slo, shi, snode, harr, start, t0, goal, service, final,
        not_before, max_expansions, INF_TICKS)
    if st < 0:
        return None
    chain = [int(st)]
    while parent[chain[-1]] >= 0:
        chain.append(int(parent[chain[-1]]))
    chain.reverse()
    visits = [Visit(int(snode[chain[0]]), t0)]
    durations: list[int] = []
    for prev, s2 in zip(chain, chain[1:], strict=False):
        visits[-1].depart = int(pdep[s2])
        durations.append(int(pdur[s2]))
        visits.append(Visit(int(snode[s2]), int(pdep[s2] + pdur[s2])))
        del prev
    if len(visits) == 1:
        visits[0].arrive = t0
    return visits, durations
