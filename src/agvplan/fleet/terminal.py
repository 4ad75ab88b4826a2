"""A parametric automated container terminal on a grid, and its task generator (issue 5, point 6).

The layout follows ``shared/data/terminal/README.md`` section 3 (one cell is about one AGV lane,
4 m), from the sea side (row 0, top) inwards:

* row 0: quay wall (blocked);
* ``qc_lanes`` rows: QC interchange lanes; the Q quay-crane handover points lie in the first
  lane, evenly spaced along the quay;
* ``buffer_lanes`` rows: buffer / parking lanes (the AGV depots are in the first of them, every
  other cell, so the lanes stay passable);
* ``driving_lanes`` rows: driving lanes;
* the yard: B blocks perpendicular to the quay (``block_width`` x ``block_length`` cells,
  ``block_gap`` cells apart); each block has handover bays at its sea-side end: dead-end
  pockets ``bay_depth`` cells deep, the handover point at the inner end.

Tasks: *discharge* (quay crane -> block) or *loading* (block -> quay crane), each an AGV's pick-up
and drop-off with service times; an AGV serves its tasks in turn and returns to its depot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agvplan.errors import InputError
from agvplan.fleet.instance import AgentSpec, FleetInstance, make_instance
from agvplan.grid import GridMap

__all__ = ["TerminalLayout", "Task", "make_terminal", "make_tasks", "terminal_instance"]

Cell = tuple[int, int]


@dataclass
class TerminalLayout:
    """The generated terminal: the grid and its named places."""

    grid: GridMap
    qc_points: list[Cell]
    block_points: list[list[Cell]]
    depots: list[Cell]
    blocks: list[tuple[int, int, int, int]]  # (x0, y0, x1, y1) inclusive
    rows: dict[str, tuple[int, int]] = field(default_factory=dict)  # zone -> (first, last) row


@dataclass
class Task:
    """One container move: ``kind`` is ``discharge`` (QC -> block) or ``loading``."""

    kind: str
    pickup: Cell
    dropoff: Cell
    pickup_service: int
    dropoff_service: int


def make_terminal(
    cranes: int = 2,
    blocks: int = 4,
    *,
    qc_lanes: int = 3,
    buffer_lanes: int = 2,
    driving_lanes: int = 4,
    block_width: int = 4,
    block_gap: int = 2,
    block_length: int = 8,
    bay_depth: int = 2,
    bays_per_block: int = 2,
    side_margin: int = 3,
    connectivity: int = 8,
) -> TerminalLayout:
    """Generate the terminal grid (see the module docstring for the zones)."""
    for name, v, lo in (
        ("cranes", cranes, 1), ("blocks", blocks, 1), ("qc_lanes", qc_lanes, 1),
        ("buffer_lanes", buffer_lanes, 1), ("driving_lanes", driving_lanes, 1),
        ("block_width", block_width, 2), ("block_gap", block_gap, 0),
        ("block_length", block_length, 2), ("bay_depth", bay_depth, 1),
        ("bays_per_block", bays_per_block, 1), ("side_margin", side_margin, 1),
    ):
        if int(v) < lo:
            raise InputError(f"terminal: {name} must be >= {lo}, got {v}")
    if bays_per_block > block_width - 1:
        raise InputError(f"terminal: at most block_width - 1 = {block_width - 1} bays per block")
    if bay_depth >= block_length:
        raise InputError("terminal: bay_depth must be smaller than block_length")
    width = 2 * side_margin + blocks * block_width + (blocks - 1) * block_gap
    if cranes > width - 2 * side_margin:
        raise InputError(f"terminal: {cranes} cranes do not fit along a {width}-cell quay")
    y_qc = 1
    y_buf = y_qc + qc_lanes
    y_drive = y_buf + buffer_lanes
    y_yard = y_drive + driving_lanes
    height = y_yard + block_length
    blocked = np.zeros((height, width), bool)
    blocked[0, :] = True  # quay wall
    blocked[y_yard:, :] = True  # yard strip (only the bays are open)
    rects, bpoints = [], []
    for b in range(blocks):
        x0 = side_margin + b * (block_width + block_gap)
        rects.append((x0, y_yard, x0 + block_width - 1, height - 1))
        # bays spread over the block's width, one cell apart at least
        xs = np.linspace(x0, x0 + block_width - 1, bays_per_block + 2)[1:-1]
        pts = []
        for x in sorted({int(round(v)) for v in xs}):
            blocked[y_yard : y_yard + bay_depth, x] = False
            pts.append((x, y_yard + bay_depth - 1))
        bpoints.append(pts)
    span = width - 2 * side_margin
    qc = [(int(side_margin + (i + 0.5) * span / cranes), y_qc) for i in range(cranes)]
    depots = [(x, y_buf) for x in range(1, width - 1, 2)]
    if buffer_lanes >= 3:
        depots += [(x, y_buf + 2) for x in range(1, width - 1, 2)]
    grid = GridMap(blocked, f"terminal-q{cranes}-b{blocks}", connectivity=connectivity)
    rows = {
        "quay": (0, 0),
        "qc_interchange": (y_qc, y_buf - 1),
        "buffer": (y_buf, y_drive - 1),
        "driving": (y_drive, y_yard - 1),
        "yard": (y_yard, height - 1),
    }
    return TerminalLayout(grid, qc, bpoints, depots, rects, rows)


def make_tasks(
    layout: TerminalLayout,
    n_tasks: int,
    rng: np.random.Generator,
    *,
    qc_service: int = 3,
    block_service: int = 2,
) -> list[Task]:
    """``n_tasks`` random discharge / loading moves between quay cranes and block bays."""
    if n_tasks < 0:
        raise InputError(f"--tasks must be >= 0, got {n_tasks}")
    tasks = []
    bays = [p for pts in layout.block_points for p in pts]
    for k in range(n_tasks):
        qc = layout.qc_points[k % len(layout.qc_points)]
        bay = bays[int(rng.integers(len(bays)))]
        if rng.random() < 0.5:
            tasks.append(Task("discharge", qc, bay, qc_service, block_service))
        else:
            tasks.append(Task("loading", bay, qc, block_service, qc_service))
    return tasks


def terminal_instance(
    layout: TerminalLayout, n_agvs: int, tasks: list[Task], *, stagger: int = 2
) -> FleetInstance:
    """AGVs parked at the depots; AGV k serves tasks k, k + N, ... then returns to its depot.

    AGV k is released at step ``stagger * k`` (a simple dispatching rhythm).
    """
    if n_agvs < 1:
        raise InputError(f"--agvs must be >= 1, got {n_agvs}")
    if n_agvs > len(layout.depots):
        raise InputError(
            f"{n_agvs} AGVs need {n_agvs} depots; this terminal has {len(layout.depots)} "
            "(add blocks or buffer lanes)"
        )
    agents = []
    for k in range(n_agvs):
        goals: list[Cell] = []
        services: list[int] = []
        for task in tasks[k::n_agvs]:
            goals += [task.pickup, task.dropoff]
            services += [task.pickup_service, task.dropoff_service]
        goals.append(layout.depots[k])
        services.append(0)
        agents.append(
            AgentSpec(f"agv{k}", layout.depots[k], goals, services, release=stagger * k)
        )
    return make_instance(layout.grid, agents)
