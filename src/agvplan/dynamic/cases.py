"""Show cases of the local planner: one generated scenario per decision kind (paper Fig. 7).

The paper's Fig. 7 shows the AGV among moving obstacles in a head-on, a side and an
unreachable-local-target situation (SPEC 7.5). :func:`showcase` generates scenarios of one kind
(:func:`agvplan.dynamic.generate.generate_scenarios`, relative to the global path) until a run
shows the decision that characterises the kind and reaches the goal; :func:`paper_cases` does
this for the three kinds on the classic map with the paper's start and goal. The figure itself
is drawn by :func:`agvplan.viz.dynamic.dynamic_figure`.
"""

from __future__ import annotations

from collections.abc import Sequence

from agvplan.dynamic.generate import generate_scenarios
from agvplan.dynamic.scenario import parse_scenario
from agvplan.dynamic.simulate import SimResult
from agvplan.grid import GridMap

__all__ = ["CASE_EVENTS", "PAPER_CASES", "paper_cases", "shows_decision", "showcase"]

#: The decision that characterises each kind of case (paper Fig. 7 / Fig. 4); any one of the set.
CASE_EVENTS: dict[str, set[str]] = {
    "head-on": {"local_replan"},
    "side": {"side_wait"},
    "unreachable": {"block_bypass", "global_replan"},
    "random": set(),
}

#: The kinds drawn in the paper's Fig. 7.
PAPER_CASES = ("head-on", "side", "unreachable")


def shows_decision(kind: str, run: SimResult) -> bool:
    """Whether ``run`` reached the goal and made one of the decisions of ``CASE_EVENTS[kind]``
    (any reaching run for a kind without one)."""
    want = CASE_EVENTS.get(kind, set())
    return run.reached and (not want or bool(want & {e["kind"] for e in run.events}))


def showcase(
    kind: str,
    grid: GridMap,
    start: tuple[int, int],
    goal: tuple[int, int],
    map_ref: dict,
    *,
    seed: int = 0,
    tries: int = 40,
) -> SimResult:
    """The run of the first generated scenario (generator seeds ``seed, seed + 1, ...``, at most
    ``tries``) that reaches the goal and shows one of ``CASE_EVENTS[kind]``; the first run when
    none does. ``map_ref`` is how the generated scenarios name ``grid`` (``{"builtin": NAME}``,
    ``{"map": PATH}`` or ``{"grid": rows}``, as in a scenario file)."""
    first: SimResult | None = None
    for k in range(tries):
        doc = generate_scenarios(kind, grid, 1, map_ref=map_ref,
                                 seed=seed + k, start=start, goal=goal)[0]
        res = parse_scenario(doc, f"{kind} scenario").run()
        first = first or res
        if shows_decision(kind, res):
            return res
    assert first is not None  # tries >= 1
    return first


def paper_cases(
    seed: int = 0, kinds: Sequence[str] = PAPER_CASES
) -> tuple[GridMap, list[tuple[str, SimResult]]]:
    """Fig. 7: a :func:`showcase` of each kind on the classic map, from the paper's start (1, 19)
    to its goal (19, 1) (cells (0, 1) and (18, 19)). Returns the map and ``(kind, run)`` pairs."""
    from agvplan.api import PAPER_GOAL, PAPER_START, builtin_map

    grid = builtin_map("classic")
    start, goal = grid.from_paper(*PAPER_START), grid.from_paper(*PAPER_GOAL)
    cases = [(kind, showcase(kind, grid, start, goal, {"builtin": "classic"}, seed=seed))
             for kind in kinds]
    return grid, cases
