"""fleet.execute.count_collisions against a plain pairwise count written from the definitions."""

from __future__ import annotations

import numpy as np

from agvplan.fleet.execute import count_collisions


def pairwise(paths):
    horizon = max((len(p) for p in paths), default=0)

    def at(p, t):
        return p[min(t, len(p) - 1)] if p else None

    n = 0
    for t in range(horizon):
        cells = [at(p, t) for p in paths]
        for c in set(cells) - {None}:
            n += cells.count(c) - 1  # vertex: a cell holding k agents is k - 1 collisions
        for i in range(len(paths)):
            for j in range(i + 1, len(paths)):
                a0, b0 = at(paths[i], t), at(paths[j], t)
                if t + 1 >= horizon:
                    continue
                a1, b1 = at(paths[i], t + 1), at(paths[j], t + 1)
                if None in (a0, a1, b0, b1) or a0 == a1 or b0 == b1:
                    continue
                if (a0, a1) == (b1, b0):
                    n += 1  # swap
                diag = a0[0] != a1[0] and a0[1] != a1[1] and b0[0] != b1[0] and b0[1] != b1[1]
                if diag and {b0, b1} == {(a1[0], a0[1]), (a0[0], a1[1])}:
                    n += 1  # crossing
    return n


def test_count_collisions_matches_the_pairwise_definition():
    rng = np.random.default_rng(7)
    moves = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1)]
    checked = 0
    for _ in range(300):
        n_agents = int(rng.integers(2, 7))
        paths = []
        for _ in range(n_agents):
            c = (int(rng.integers(0, 4)), int(rng.integers(0, 4)))
            p = [c]
            for _ in range(int(rng.integers(1, 8))):
                dx, dy = moves[int(rng.integers(len(moves)))]
                c = (min(3, max(0, c[0] + dx)), min(3, max(0, c[1] + dy)))
                p.append(c)
            if rng.random() < 0.2:
                p = [None] * int(rng.integers(1, 3)) + p
            paths.append(p)
        expected = pairwise(paths)
        assert count_collisions(paths) == expected
        checked += expected > 0
    assert checked > 50  # the random cases do collide
