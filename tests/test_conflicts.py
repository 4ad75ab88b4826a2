"""agvplan.conflicts against the definitions, over every pair of moves inside a 3x3 block."""

from __future__ import annotations

import itertools

from agvplan.conflicts import crosses, move_conflict

CELLS = [(x, y) for x in range(3) for y in range(3)]
STEPS = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]


def _moves():
    for c in CELLS:
        for dx, dy in STEPS:
            d = (c[0] + dx, c[1] + dy)
            if d in CELLS:
                yield c, d


def _geometric_cross(a0, a1, o0, o1):
    """Two diagonal unit segments that meet in their common midpoint without being the same."""
    diag = abs(a1[0] - a0[0]) == 1 and abs(a1[1] - a0[1]) == 1
    odiag = abs(o1[0] - o0[0]) == 1 and abs(o1[1] - o0[1]) == 1
    same_mid = (a0[0] + a1[0], a0[1] + a1[1]) == (o0[0] + o1[0], o0[1] + o1[1])
    return diag and odiag and same_mid and {a0, a1} != {o0, o1}


def _expected(a0, a1, o0, o1):
    """From the definitions: same end cell; exchanged cells; crossing diagonals."""
    if a1 == o1:
        return "vertex"
    if a0 == a1 or o0 == o1:
        return None
    if (a0, a1) == (o1, o0):
        return "swap"
    return "crossing" if _geometric_cross(a0, a1, o0, o1) else None


def test_move_conflict_matches_the_definitions_on_every_pair():
    kinds = set()
    for (a0, a1), (o0, o1) in itertools.product(list(_moves()), repeat=2):
        want = _expected(a0, a1, o0, o1)
        assert move_conflict(a0, a1, o0, o1) == want, (a0, a1, o0, o1)
        assert crosses(a0, a1, o0, o1) == _geometric_cross(a0, a1, o0, o1), (a0, a1, o0, o1)
        kinds.add(want)
    assert kinds == {None, "vertex", "swap", "crossing"}


def test_absent_vehicles_never_conflict():
    assert move_conflict((0, 0), (1, 1), None, None) is None
    assert move_conflict((0, 0), (1, 1), (1, 0), None) is None
    assert move_conflict((0, 0), (1, 1), None, (1, 1)) == "vertex"  # appears on the cell
    assert move_conflict((0, 0), (1, 1), None, (0, 1)) is None
