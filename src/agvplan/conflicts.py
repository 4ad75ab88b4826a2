"""Conflicts between two moves made in the same time step (SPEC 7.2 and 8.2).

Two vehicles moving ``a0 -> a1`` and ``o0 -> o1`` in one step collide when they end on the same
cell (a *vertex* or node conflict), exchange their cells (a *swap*: head-on on one road section)
or move along the two diagonals of the same 2x2 block (a *crossing*). The moving-obstacle
window, the fleet execution and the fleet schedule checks use these functions; the compiled
planners (PSO fitness, fleet reservations) carry their own numba versions of the same rules.
"""

from __future__ import annotations

__all__ = ["crosses", "is_diagonal", "move_conflict", "other_diagonal"]

Cell = tuple[int, int]


def is_diagonal(u: Cell, v: Cell) -> bool:
    """Whether the move ``u -> v`` changes both coordinates."""
    return u[0] != v[0] and u[1] != v[1]


def other_diagonal(u: Cell, v: Cell) -> tuple[Cell, Cell]:
    """The two cells of the other diagonal of the 2x2 block that the diagonal move ``u -> v``
    crosses: ``(v_x, u_y)`` and ``(u_x, v_y)``."""
    return (v[0], u[1]), (u[0], v[1])


def crosses(u: Cell, v: Cell, p: Cell, q: Cell) -> bool:
    """Whether the moves ``u -> v`` and ``p -> q`` are the two diagonals of one 2x2 block."""
    if not (is_diagonal(u, v) and is_diagonal(p, q)):
        return False
    return {p, q} == set(other_diagonal(u, v))


def move_conflict(a0: Cell, a1: Cell, o0: Cell | None, o1: Cell | None) -> str | None:
    """Conflict of the move ``a0 -> a1`` with the move ``o0 -> o1`` (SPEC 7.2).

    Returns ``"vertex"``, ``"swap"``, ``"crossing"`` or ``None``; a ``None`` position is a
    vehicle that is absent at that time (no conflict)."""
    if o1 is None:
        return None
    if a1 == o1:
        return "vertex"
    if o0 is None or a0 == a1 or o0 == o1:
        return None
    if a0 == o1 and a1 == o0:
        return "swap"
    if crosses(a0, a1, o0, o1):
        return "crossing"
    return None
