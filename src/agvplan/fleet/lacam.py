"""LaCAM*: lazy constraints addition search over configurations (Okumura, AAAI 2023 and IJCAI 2023,
"Improving LaCAM for scalable eventually optimal multi-agent pathfinding").

The high level is a depth-first search over *configurations* (the cells of all AGVs at one time
step). Each high-level node keeps a queue of *low-level constraints*: a chain "AGV
``order[0]`` moves to ``u0``, AGV ``order[1]`` to ``u1``, ..." grown one AGV at a time (breadth
first over the AGV's neighbour cells and its own cell) each time the node is visited; PIBT
(:func:`agvplan.fleet.pibt.pibt_configure`) completes the constrained AGVs' moves into a
successor configuration. Since a node's constraint tree eventually enumerates every joint move,
every configuration reachable from the start is generated: the search is **complete** and ends
with :data:`EXHAUSTED` when no plan exists.

LaCAM* makes it **anytime and eventually optimal**: the configuration graph keeps its edges; when
a known configuration is met again, the cost-to-come ``g`` of its subtree is corrected by a
Dijkstra update (the *rewrite*) and the node is searched again; once a goal configuration is
known, nodes with ``g + h`` at or above its cost are pruned. The edge cost is the *sum of loss*
(the AGVs that are not on their goals both before and after the step); on the found plan the
schedule's sum of costs (arrival times) is computed afterwards.

All state lives in numpy arrays (:class:`LacamSearch`), so the compiled kernel runs for an
iteration budget, returns, and is resumed; the caller owns the clock.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from agvplan.fleet.pibt import distance_table, pibt_configure
from agvplan.grid import GridMap
from agvplan.planners._heap import heap_pop, heap_push_grow

__all__ = ["BUDGET", "EXHAUSTED", "FOUND", "IMPROVED", "LacamSearch"]

#: Kernel return codes: budget used up (call again), first goal found, goal cost improved,
#: search space exhausted, and the arrays that must grow first.
BUDGET, FOUND, IMPROVED, EXHAUSTED = 0, 1, 2, 3
_GROW_NODES, _GROW_CONS, _GROW_EDGES, _GROW_OPEN = 4, 5, 6, 7

# meta fields
_NN, _NC, _NE, _NO, _GOAL, _GOAL_G, _ITERS, _BOUND = 0, 1, 2, 3, 4, 5, 6, 7


@nb.njit(cache=True, inline="always")
def _hash(q):  # pragma: no cover - compiled
    h = np.int64(-3750763034362895579)
    for i in range(q.shape[0]):
        h = (h ^ np.int64(q[i])) * np.int64(1099511628211)
    return h


@nb.njit(cache=True)
def _lookup(table, hashes, cfg, q, h):  # pragma: no cover - compiled
    """Slot of configuration ``q`` in the hash table: (slot, node or -1)."""
    mask = table.shape[0] - 1
    s = h & mask
    while True:
        k = table[s]
        if k < 0:
            return s, -1
        if hashes[k] == h:
            same = True
            for i in range(q.shape[0]):
                if cfg[k, i] != q[i]:
                    same = False
                    break
            if same:
                return s, k
        s = (s + 1) & mask


@nb.njit(cache=True)
def rehash(table, hashes, n_nodes):  # pragma: no cover - compiled
    """Rebuild the hash table of the first ``n_nodes`` nodes (after the arrays grew)."""
    table[:] = -1
    mask = table.shape[0] - 1
    for k in range(n_nodes):
        s = hashes[k] & mask
        while table[s] >= 0:
            s = (s + 1) & mask
        table[s] = k


@nb.njit(cache=True, inline="always")
def _loss(cfg, a, b, goals):  # pragma: no cover - compiled
    """Sum-of-loss edge cost between nodes ``a`` and ``b``."""
    c = 0
    for i in range(goals.shape[0]):
        if cfg[a, i] != goals[i] or cfg[b, i] != goals[i]:
            c += 1
    return c


@nb.njit(cache=True)
def _rewrite(start, cfg, goals, g, parent, ehead, e_to, e_next, queue, inq):
    # pragma: no cover - compiled
    """Dijkstra-like correction of ``g`` and ``parent`` from node ``start`` along known edges
    (label correcting with a FIFO ring; edge costs are >= 1)."""
    cap = queue.shape[0]
    head, size = 0, 1
    queue[0] = start
    inq[start] = True
    while size > 0:
        u = queue[head]
        head = (head + 1) % cap
        size -= 1
        inq[u] = False
        e = ehead[u]
        while e >= 0:
            w = e_to[e]
            c = g[u] + _loss(cfg, u, w, goals)
            if c < g[w]:
                g[w] = c
                parent[w] = u
                if not inq[w]:
                    queue[(head + size) % cap] = w
                    size += 1
                    inq[w] = True
            e = e_next[e]


@nb.njit(cache=True)
def _new_node(k, q, par, gval, cfg, prio, order, parent, g, h, hashes, qhead, qtail, ehead,
              dist, goals, c_parent, c_who, c_where, c_depth, c_next, meta, hv):
    # pragma: no cover - compiled
    n = goals.shape[0]
    hsum = 0
    for i in range(n):
        cfg[k, i] = q[i]
        hsum += dist[i, q[i]]
        if par < 0:
            prio[k, i] = dist[i, q[i]] / (dist.shape[1] + 1.0)
        elif q[i] == goals[i]:
            prio[k, i] = prio[par, i] - np.floor(prio[par, i])
        else:
            prio[k, i] = prio[par, i] + 1.0
    order[k] = np.argsort(-prio[k], kind="mergesort").astype(np.int32)
    parent[k] = par
    g[k] = gval
    h[k] = hsum
    hashes[k] = hv
    ehead[k] = -1
    c = meta[_NC]
    meta[_NC] = c + 1
    c_parent[c] = -1
    c_who[c] = -1
    c_where[c] = -1
    c_depth[c] = 0
    c_next[c] = -1
    qhead[k] = c
    qtail[k] = c
    meta[_NN] = k + 1


@nb.njit(cache=True)
def lacam_kernel(nbr, dist, goals, width, budget, rng, meta,
                 cfg, prio, order, parent, g, h, hashes, qhead, qtail, ehead, table,
                 c_parent, c_who, c_where, c_depth, c_next, e_to, e_next, open_, queue, inq,
                 occ_now, occ_next, nxt, cand, key, pos):  # pragma: no cover - compiled
    """Run LaCAM* for up to ``budget`` high-level iterations (see the module docstring).

    Node 0 (the start) must exist. Returns a code: :data:`BUDGET`, :data:`FOUND`,
    :data:`IMPROVED`, :data:`EXHAUSTED` or a request to grow an array (then nothing changed).
    """
    n = goals.shape[0]
    n_cells = nbr.shape[0]
    it = 0
    while it < budget:
        if meta[_NN] >= cfg.shape[0] or meta[_NN] >= queue.shape[0]:
            return _GROW_NODES
        if meta[_NC] + 10 > c_parent.shape[0]:
            return _GROW_CONS
        if meta[_NE] + 1 >= e_to.shape[0]:
            return _GROW_EDGES
        if meta[_NO] + 1 >= open_.shape[0]:
            return _GROW_OPEN
        if meta[_NO] == 0:
            return EXHAUSTED
        it += 1
        meta[_ITERS] += 1
        node = open_[meta[_NO] - 1]
        goal = meta[_GOAL]
        if goal < 0 and h[node] == 0:
            meta[_GOAL] = node
            meta[_GOAL_G] = g[node]
            return FOUND
        if goal >= 0 and g[node] + h[node] >= min(g[goal], meta[_BOUND]):
            meta[_NO] -= 1
            continue
        c = qhead[node]
        if c < 0:
            meta[_NO] -= 1
            continue
        qhead[node] = c_next[c]
        if qhead[node] < 0:
            qtail[node] = -1
        depth = c_depth[c]
        if depth < n:  # grow the constraint tree by one AGV, its moves in random order
            i = order[node, depth]
            u = cfg[node, i]
            m = 0
            for d in range(8):
                if nbr[u, d] >= 0:
                    m += 1
            r = rng.integers(0, m + 1)
            for a in range(m + 1):
                b = (a + r) % (m + 1)
                v = u
                if b < m:
                    cnt = 0
                    for d in range(8):
                        if nbr[u, d] >= 0:
                            if cnt == b:
                                v = nbr[u, d]
                                break
                            cnt += 1
                k = meta[_NC]
                meta[_NC] = k + 1
                c_parent[k] = c
                c_who[k] = i
                c_where[k] = v
                c_depth[k] = depth + 1
                c_next[k] = -1
                if qtail[node] < 0:
                    qhead[node] = k
                else:
                    c_next[qtail[node]] = k
                qtail[node] = k
        # configuration generator: the constraints, then PIBT for the others
        for i in range(n):
            pos[i] = cfg[node, i]
            occ_now[pos[i]] = i
            nxt[i] = -1
        ok = True
        k = c
        while k >= 0 and c_who[k] >= 0:
            i = c_who[k]
            v = c_where[k]
            if occ_next[v] >= 0:
                ok = False
                break
            occ_next[v] = i
            nxt[i] = v
            k = c_parent[k]
        if ok:  # swaps and crossings among the constrained moves
            k = c
            while k >= 0 and c_who[k] >= 0:
                i = c_who[k]
                u = pos[i]
                v = c_where[k]
                j = occ_now[v]
                if j >= 0 and j != i and nxt[j] == u:
                    ok = False
                    break
                x, y, x2, y2 = u % width, u // width, v % width, v // width
                if x != x2 and y != y2:
                    p = y * width + x2
                    q = y2 * width + x
                    jp, jq = occ_now[p], occ_now[q]
                    if (jp >= 0 and nxt[jp] == q) or (jq >= 0 and nxt[jq] == p):
                        ok = False
                        break
                k = c_parent[k]
        if ok:
            tiebreak = rng.random(n_cells)
            ok = pibt_configure(nbr, dist, pos, goals, order[node], tiebreak, width, occ_now,
                                occ_next, nxt, cand, key)
        for i in range(n):
            occ_now[pos[i]] = -1
            if nxt[i] >= 0:
                occ_next[nxt[i]] = -1
        if not ok:
            continue
        hv = _hash(nxt)
        slot, known = _lookup(table, hashes, cfg, nxt, hv)
        e = meta[_NE]
        meta[_NE] = e + 1
        e_next[e] = ehead[node]
        ehead[node] = e
        if known >= 0:
            e_to[e] = known
            if g[node] + _loss(cfg, node, known, goals) < g[known]:
                _rewrite(node, cfg, goals, g, parent, ehead, e_to, e_next, queue, inq)
            open_[meta[_NO]] = known
            meta[_NO] += 1
            goal = meta[_GOAL]
            if goal >= 0 and g[goal] < meta[_GOAL_G]:
                meta[_GOAL_G] = g[goal]
                return IMPROVED
            continue
        k = meta[_NN]
        e_to[e] = k
        table[slot] = k
        loss = 0
        for i in range(n):
            if pos[i] != goals[i] or nxt[i] != goals[i]:
                loss += 1
        _new_node(k, nxt, node, g[node] + loss, cfg, prio, order, parent, g, h, hashes, qhead,
                  qtail, ehead, dist, goals, c_parent, c_who, c_where, c_depth, c_next, meta, hv)
        open_[meta[_NO]] = k
        meta[_NO] += 1
    return BUDGET


@nb.njit(cache=True)
def _init_root(starts, cfg, prio, order, parent, g, h, hashes, qhead, qtail, ehead, table, dist,
               goals, c_parent, c_who, c_where, c_depth, c_next, meta, open_):
    # pragma: no cover - compiled
    hv = _hash(starts)
    slot, _ = _lookup(table, hashes, cfg, starts, hv)
    table[slot] = 0
    _new_node(0, starts, -1, 0, cfg, prio, order, parent, g, h, hashes, qhead, qtail, ehead,
              dist, goals, c_parent, c_who, c_where, c_depth, c_next, meta, hv)
    open_[0] = 0
    meta[_NO] = 1


@nb.njit(cache=True)
def _exact_soc(cfg, goals, ehead, e_to, e_next, n_nodes):  # pragma: no cover - compiled
    """Nodes of a least-sum-of-costs path from node 0 on the known graph (see
    :meth:`LacamSearch.exact_plan`): a finished AGV stays on its goal and costs nothing more,
    every other AGV costs one per step."""
    n = goals.shape[0]
    m = 1 << n
    full = m - 1
    gm = np.zeros(n_nodes, np.int64)
    for k in range(n_nodes):
        for i in range(n):
            if cfg[k, i] == goals[i]:
                gm[k] |= 1 << i
    big = np.int64(1) << 60
    best = np.full(n_nodes * m, big, np.int64)
    par = np.full(n_nodes * m, -1, np.int64)
    closed = np.zeros(n_nodes * m, np.bool_)
    keys = np.empty(1024, np.float64)
    items = np.empty(1024, np.int64)
    size = np.zeros(1, np.int64)
    best[0] = 0
    keys, items = heap_push_grow(keys, items, size, 0.0, 0)
    target = -1
    while size[0] > 0:
        _, s = heap_pop(keys, items, size)
        if closed[s]:
            continue
        closed[s] = True
        node = s // m
        mask = s % m
        if mask == full:
            target = s
            break
        free = gm[node] & ~mask
        for i in range(n):  # finish an AGV on its goal: no cost
            if free >> i & 1:
                s2 = s | (1 << i)
                if best[s] < best[s2]:
                    best[s2] = best[s]
                    par[s2] = s
                    keys, items = heap_push_grow(keys, items, size, float(best[s2]), s2)
        step = 0
        for i in range(n):
            if not mask >> i & 1:
                step += 1
        e = ehead[node]
        while e >= 0:
            w = e_to[e]
            if gm[w] & mask == mask:
                s2 = w * m + mask
                if best[s] + step < best[s2]:
                    best[s2] = best[s] + step
                    par[s2] = s
                    keys, items = heap_push_grow(keys, items, size, float(best[s2]), s2)
            e = e_next[e]
    if target < 0:
        return np.empty(0, np.int64)
    count = 0
    s = target
    while s >= 0:
        if par[s] < 0 or par[s] // m != s // m:
            count += 1
        s = par[s]
    chain = np.empty(count, np.int64)
    s = target
    k = count - 1
    while s >= 0:
        if par[s] < 0 or par[s] // m != s // m:
            chain[k] = s // m
            k -= 1
        s = par[s]
    return chain


def _grown(arr: np.ndarray, cap: int, fill: int | float = -1) -> np.ndarray:
    out = np.full((cap, *arr.shape[1:]), fill, arr.dtype)
    out[: arr.shape[0]] = arr
    return out


class LacamSearch:
    """A resumable LaCAM* search on one instance.

    Parameters
    ----------
    grid : GridMap
        The map and its move model.
    starts, goals : array of int
        Flat start and goal cells of the AGVs (distinct each).
    rng : numpy.random.Generator
        The run's generator (tie-breaks and the order of constraint moves).
    dist : array, optional
        ``distance_table(grid, goals)``.
    max_bytes : int
        Memory budget of the node arrays; :meth:`run` returns :data:`EXHAUSTED`-like ``"memory"``
        once it is reached.
    """

    def __init__(
        self,
        grid: GridMap,
        starts: np.ndarray,
        goals: np.ndarray,
        rng: np.random.Generator,
        *,
        dist: np.ndarray | None = None,
        max_bytes: int = 1 << 30,
    ) -> None:
        self.grid = grid
        self.nbr = grid.neighbor_table()
        self.goals = np.ascontiguousarray(goals, np.int64)
        starts = np.ascontiguousarray(starts, np.int64)
        n = len(starts)
        self.n = n
        self.dist = distance_table(grid, self.goals) if dist is None else dist
        self.rng = rng
        self.max_nodes = max(1024, int(max_bytes // (12 * n + 96)))
        cap = 256
        self.meta = np.zeros(8, np.int64)
        self.meta[_GOAL] = -1
        self.meta[_BOUND] = 1 << 60
        self.cfg = np.zeros((cap, n), np.int32)
        self.prio = np.zeros((cap, n), np.float32)
        self.order = np.zeros((cap, n), np.int32)
        self.node1 = {k: np.full(cap, -1, np.int64) for k in
                      ("parent", "g", "h", "hashes", "qhead", "qtail", "ehead", "queue")}
        self.inq = np.zeros(cap, np.bool_)
        self.table = np.full(4 * cap, -1, np.int64)
        self.cons = {k: np.full(4 * cap, -1, np.int64) for k in
                     ("c_parent", "c_who", "c_where", "c_depth", "c_next")}
        self.e_to = np.full(4 * cap, -1, np.int64)
        self.e_next = np.full(4 * cap, -1, np.int64)
        self.open_ = np.full(4 * cap, -1, np.int64)
        n_cells = self.nbr.shape[0]
        self.work = (np.full(n_cells, -1, np.int64), np.full(n_cells, -1, np.int64),
                     np.full(n, -1, np.int64), np.empty((n, 9), np.int64),
                     np.empty((n, 9), np.float64), np.empty(n, np.int64))
        nd, c = self.node1, self.cons
        _init_root(starts, self.cfg, self.prio, self.order, nd["parent"], nd["g"], nd["h"],
                   nd["hashes"], nd["qhead"], nd["qtail"], nd["ehead"], self.table, self.dist,
                   self.goals, c["c_parent"], c["c_who"], c["c_where"], c["c_depth"],
                   c["c_next"], self.meta, self.open_)

    @property
    def n_nodes(self) -> int:
        """High-level nodes (distinct configurations) generated."""
        return int(self.meta[_NN])

    @property
    def goal_cost(self) -> int | None:
        """Sum of loss of the best plan found (None before the first)."""
        return None if self.meta[_GOAL] < 0 else int(self.node1["g"][self.meta[_GOAL]])

    def set_bound(self, cost: int) -> None:
        """Prune nodes whose ``g + h`` reaches ``cost`` (the sum of costs of the best plan
        known; sum of loss <= sum of costs, so no better plan is cut off)."""
        self.meta[_BOUND] = min(int(self.meta[_BOUND]), int(cost))

    def exact_plan(self, max_states: int = 1 << 21) -> np.ndarray | None:
        """After :data:`EXHAUSTED`: the plan of least *sum of costs* on the explored
        configuration graph (every configuration reachable at a cost below the bound, with all
        its moves), by Dijkstra over (configuration, AGVs finished at their goals); None when
        there is no goal or ``n_nodes * 2**n`` exceeds ``max_states``."""
        if self.meta[_GOAL] < 0 or self.n > 20 or self.n_nodes << self.n > max_states:
            return None
        chain = _exact_soc(self.cfg, self.goals, self.node1["ehead"], self.e_to, self.e_next,
                           self.n_nodes)
        if chain.shape[0] == 0:
            return None
        return self.cfg[chain].astype(np.int64)

    def _grow(self, code: int) -> bool:
        """Grow the array that ``code`` asks for; False when the memory budget is reached."""
        if code == _GROW_NODES:
            cap = self.cfg.shape[0]
            if cap >= self.max_nodes:
                return False
            new = min(2 * cap, self.max_nodes)
            self.cfg = _grown(self.cfg, new, 0)
            self.prio = _grown(self.prio, new, 0)
            self.order = _grown(self.order, new, 0)
            self.node1 = {k: _grown(v, new) for k, v in self.node1.items()}
            self.inq = _grown(self.inq, new, False)
            self.table = np.full(4 * new, -1, np.int64)
            rehash(self.table, self.node1["hashes"], self.n_nodes)
        elif code == _GROW_CONS:
            cap = self.cons["c_parent"].shape[0]
            self.cons = {k: _grown(v, 2 * cap) for k, v in self.cons.items()}
        elif code == _GROW_EDGES:
            cap = self.e_to.shape[0]
            self.e_to = _grown(self.e_to, 2 * cap)
            self.e_next = _grown(self.e_next, 2 * cap)
        else:
            self.open_ = _grown(self.open_, 2 * self.open_.shape[0])
        return True

    def run(self, budget: int) -> str:
        """Up to ``budget`` high-level iterations: ``"budget"``, ``"found"``, ``"improved"``,
        ``"exhausted"`` or ``"memory"`` (the node budget is used up)."""
        while True:
            nd, c = self.node1, self.cons
            code = lacam_kernel(
                self.nbr, self.dist, self.goals, self.grid.width, int(budget), self.rng,
                self.meta, self.cfg, self.prio, self.order, nd["parent"], nd["g"], nd["h"],
                nd["hashes"], nd["qhead"], nd["qtail"], nd["ehead"], self.table, c["c_parent"],
                c["c_who"], c["c_where"], c["c_depth"], c["c_next"], self.e_to, self.e_next,
                self.open_, nd["queue"], self.inq, *self.work,
            )
            if code >= _GROW_NODES:
                if not self._grow(code):
                    return "memory"
                continue
            return ("budget", "found", "improved", "exhausted")[code]

    def plan(self) -> np.ndarray:
        """Configurations ``(T + 1, n)`` (flat cells) of the best plan found."""
        k = int(self.meta[_GOAL])
        if k < 0:
            raise ValueError("no plan found yet")
        chain = []
        parent = self.node1["parent"]
        while k >= 0:
            chain.append(k)
            k = int(parent[k])
        return self.cfg[chain[::-1]].astype(np.int64)
