"""Distance tables to goal cells, computed on demand and kept in a bounded cache."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from agvplan.lifelong.kernels import bfs_distances

__all__ = ["DistanceTables"]


class DistanceTables:
    """Rows of one ``(capacity, cells)`` array, one per goal cell, least recently used evicted.

    Parameters
    ----------
    nbr : int32[cells, 4]
        The move graph (:func:`agvplan.lifelong.kernels.neighbour_table`).
    capacity : int
        Most tables kept (each is ``4 * cells`` bytes).
    """

    def __init__(self, nbr: np.ndarray, capacity: int = 4096) -> None:
        self.nbr = nbr
        cells = nbr.shape[0]
        self.capacity = max(1, min(capacity, max(64, (512 << 20) // (4 * cells))))
        self.table = np.empty((0, cells), dtype=np.int32)
        self.slot_of: OrderedDict[int, int] = OrderedDict()
        self.free_slots: list[int] = []

    def slot(self, goal: int) -> int:
        """Row of ``goal``'s table (computed if needed)."""
        s = self.slot_of.get(goal)
        if s is not None:
            self.slot_of.move_to_end(goal)
            return s
        if not self.free_slots:
            if len(self.slot_of) < self.capacity:
                grow = max(16, len(self.slot_of))
                start = self.table.shape[0]
                extra = np.empty((grow, self.table.shape[1]), dtype=np.int32)
                self.table = np.concatenate([self.table, extra])
                self.free_slots = list(range(start + grow - 1, start - 1, -1))
            else:
                _, old = self.slot_of.popitem(last=False)
                self.free_slots.append(old)
        s = self.free_slots.pop()
        bfs_distances(self.nbr, goal, self.table[s])
        self.slot_of[goal] = s
        return s

    def slots(self, goals: np.ndarray) -> np.ndarray:
        """Rows of many goals (``-1`` stays ``-1``: no goal)."""
        out = np.full(goals.shape[0], -1, dtype=np.int32)
        self.capacity = max(self.capacity, len(set(goals.tolist())) + 1)
        for i, g in enumerate(goals.tolist()):
            if g >= 0:
                out[i] = self.slot(g)
        return out

    def distance(self, source: int, goal: int) -> int:
        """Steps from ``source`` to ``goal`` (:data:`UNREACHED` if none)."""
        s = self.slot(goal)
        return int(self.table[s, source])

