"""The terminal demo: a small generated container terminal, a handful of
AGVs serving quay cranes and yard blocks, ITW planning, execution with random delays and two
manned vehicles crossing the apron, and a folder with the GIF, the schedule and a short report.

``agvplan demo`` (``cli/demo.py``) calls :func:`run_terminal_demo` and prints its summary.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agvplan.fleet import plan_fleet
from agvplan.fleet.execute import Execution, execute_schedule
from agvplan.fleet.instance import dump_fleet_yaml
from agvplan.fleet.schedule import FleetResult, atomic_write_text
from agvplan.fleet.terminal import TerminalLayout, make_tasks, make_terminal, terminal_instance
from agvplan.io.movingai import write_movingai_map

__all__ = ["conflict_phrases", "manned_vehicles", "run_terminal_demo", "wrap_items"]

Cell = tuple[int, int]


def wrap_items(head: str, phrases: Sequence[str], width: int, indent: str = "    ") -> list[str]:
    """``head: phrase, phrase, ...`` in lines of at most ``width`` characters, broken only
    between phrases (a phrase longer than a line gets a line of its own)."""
    lines: list[str] = []
    line = f"{head}:"
    for i, phrase in enumerate(phrases):
        piece = phrase + ("," if i < len(phrases) - 1 else "")
        if len(line) + 1 + len(piece) > width:
            lines.append(line)
            line = indent + piece
        else:
            line = f"{line} {piece}"
    lines.append(line)
    return lines


#: Readable names of the ITW conflict counters (``conflicts_resolved`` of the fleet metrics).
_CONFLICT_WORDS = {"node": "node", "swap": "swap", "crossing": "crossing",
                   "by_wait": "by waiting", "by_reroute": "by re-routing"}


def conflict_phrases(counts: dict[str, int]) -> list[str]:
    """The fleet's ``conflicts_resolved`` counters as phrases, e.g. ``["6 node", "1 swap",
    "0 crossing", "2 by waiting", "5 by re-routing"]``."""
    return [f"{v} {_CONFLICT_WORDS.get(k, k.replace('_', ' '))}" for k, v in counts.items()]


def manned_vehicles(layout: TerminalLayout, start_times: tuple[int, int] = (8, 30)):
    """Two manned vehicles crossing the apron: one along a driving lane from west to east, one
    from the quay down to the yard front and back, as timed paths (``None`` before they
    enter the apron)."""
    g = layout.grid
    y_lane = (layout.rows["driving"][0] + layout.rows["driving"][1]) // 2
    east = [(x, y_lane) for x in range(g.width)]
    x_col = (layout.qc_points[0][0] + layout.qc_points[-1][0]) // 2
    if len(layout.qc_points) == 1:
        x_col = min(g.width - 2, layout.qc_points[0][0] + 3)
    y0, y1 = layout.rows["qc_interchange"][0], layout.rows["driving"][1]
    down = [(x_col, y) for y in range(y0, y1 + 1)]
    tour = down + down[-2::-1]
    return [[None] * start_times[0] + east, [None] * start_times[1] + tour]


def _write_execution(path: Path, result: FleetResult, ex: Execution) -> None:
    """Write ``execution.json``: the execution metrics, the AGVs' executed paths, the manned
    vehicles and the scroll-window events."""
    doc = {
        "metrics": ex.metrics,
        "agvs": [
            {"id": a.spec.id, "path": [list(c) for c in p]}
            for a, p in zip([a for a in result.agents if a.solved], ex.paths, strict=True)
        ],
        "manned_vehicles": [[list(c) if c else None for c in o] for o in ex.obstacles],
        "events": ex.events,
    }
    atomic_write_text(path, json.dumps(doc) + "\n")


def _summary_items(
    layout: TerminalLayout, sizes: tuple[int, int, int, int], planner: str, delay_prob: float,
    local: str, m: dict[str, Any], e: dict[str, Any],
) -> list[tuple[str, list[str]]]:
    """The summary as ``(head, phrases)`` pairs: terminal, plan, conflicts, execution and the
    scroll-window decisions; ``sizes`` = (cranes, blocks, AGVs, tasks)."""
    cranes, blocks, agvs, tasks = sizes
    g = layout.grid
    items = [
        (f"terminal {g.width}x{g.height}",
         [f"{cranes} quay cranes", f"{blocks} yard blocks", f"{agvs} AGVs",
          f"{tasks} container moves"]),
        (f"ITW plan ({planner})",
         [f"{m['n_solved']}/{m['n_agents']} AGVs scheduled", f"makespan {m['makespan']}",
          f"sum of costs {m['sum_of_costs']} (lower bound {m['sum_of_costs_lower_bound']})",
          f"total wait {m['total_wait']}", f"planning {m['planning_time_s']:.2f} s"]),
        ("conflicts resolved", conflict_phrases(m["conflicts_resolved"])),
        (f"execution (delay p={delay_prob}, 2 manned vehicles, {local} mode)",
         [f"{e['completed']}/{e['n_agents']} arrived", f"collisions {e['collisions']}",
          f"makespan {e['makespan']} (planned {e['planned_makespan']})",
          f"delays cost {e['delay_cost']} steps"]),
    ]
    if "events" in e:
        items.append(("scroll-window decisions",
                      [f"{k.replace('_', ' ')} {v}" for k, v in e["events"].items()]))
    return items


def _report_lines(summary: list[str], m: dict[str, Any], e: dict[str, Any], files: list[str],
                  local: str, wall_s: float) -> list[str]:
    """Lines of ``report.md``: what the demo does, the summary and the metric tables."""
    return [
        "# agvplan terminal demo",
        "",
        "A generated automated container terminal (quay wall, QC interchange lanes, buffer lanes,",
        "driving lanes, yard blocks perpendicular to the quay with handover bays at their sea-side",
        "ends). Each AGV serves its container moves (discharge: quay crane to block; loading:",
        "block to quay crane) with service times at the handover points, then returns to its",
        "depot. ITW (prioritized planning with time windows: each AGV's route, then the earliest",
        "schedule on it that keeps clear of the AGVs planned before it, waiting or re-routing",
        "where they conflict) plans the fleet; the schedule is then executed with random delays",
        "and two manned vehicles crossing the apron, which the AGVs see as moving obstacles.",
        f"Execution mode: `{local}`"
        + (" (each AGV's scroll window senses the other AGVs and the vehicles, predicts their"
           " motion and waits, re-plans locally with PSO, bypasses or steps aside)."
           if local == "window" else " (every AGV keeps the schedule's order of cell visits)."),
        "",
        "## Summary",
        "",
        *[f"- {line}" for line in summary[:-1]],
        "",
        "## Plan metrics",
        "",
        "| metric | value |",
        "|---|---|",
        *[f"| {k} | {v} |" for k, v in m.items()],
        "",
        "## Execution metrics",
        "",
        "| metric | value |",
        "|---|---|",
        *[f"| {k} | {v} |" for k, v in e.items()],
        "",
        "Files: " + ", ".join(f"`{f}`" for f in files),
        "",
        f"Wall time: {wall_s:.1f} s.",
        "",
    ]


def run_terminal_demo(
    out_dir: str | Path = "agvplan-demo",
    *,
    cranes: int = 2,
    blocks: int = 3,
    agvs: int = 5,
    tasks: int = 8,
    delay_prob: float = 0.05,
    seed: int = 0,
    planner: str = "iaca-adpa+",
    planner_params: dict[str, Any] | None = None,
    gif: bool = True,
    local: str = "window",
) -> dict[str, Any]:
    """Run the demo and write ``out_dir``/{terminal.map, fleet.yaml, schedule.json,
    execution.json, terminal.png, fleet.gif, report.md}.

    ``local`` is the execution mode (:func:`agvplan.fleet.execute.execute_schedule`): by
    default every AGV runs its scroll window against the other AGVs and the manned vehicles
    (collision-free and complete on every generated terminal of ``tests/test_fleet_window.py``).

    Returns
    -------
    dict
        ``summary`` (one line per topic), ``summary_items`` (the same as ``(head, phrases)``
        pairs, for :func:`wrap_items`), the plan and execution metrics and the files written.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    layout = make_terminal(cranes, blocks)
    rng = np.random.default_rng(seed)
    inst = terminal_instance(layout, agvs, make_tasks(layout, tasks, rng))
    inst.map_path = "terminal.map"
    files = []
    write_movingai_map(layout.grid, out / "terminal.map")
    dump_fleet_yaml(inst, out / "fleet.yaml", "terminal.map")
    files += ["terminal.map", "fleet.yaml"]
    params = {"ants": 40, "iterations": 40} if planner_params is None else planner_params
    result = plan_fleet(inst, "itw", planner=planner, planner_params=params, seed=seed)
    result.write_json(out / "schedule.json")
    files.append("schedule.json")
    manned = manned_vehicles(layout)
    ex = execute_schedule(result, delay_prob=delay_prob, seed=seed, obstacles=manned,
                          local=local)
    _write_execution(out / "execution.json", result, ex)
    files.append("execution.json")
    # figures (this module is part of the CLI layer, which may draw)
    from agvplan.viz.fleet import animate_fleet, plot_terminal

    plot_terminal(layout, out / "terminal.png", result.paths(),
                  ids=[str(a.spec.id).removeprefix("agv") for a in result.agents],
                  title=f"{layout.grid.name}: {cranes} quay cranes, {blocks} yard blocks, "
                  f"ITW routes of {agvs} AGVs (as planned)")
    files.append("terminal.png")
    if gif:
        ids = [str(a.spec.id).removeprefix("agv") for a in result.agents if a.solved]
        animate_fleet(layout.grid, ex.paths, out / "fleet.gif", ids=ids, obstacles=ex.obstacles,
                      title="ITW plan, executed with delays + 2 manned vehicles")
        files.append("fleet.gif")
    m = result.metrics()
    e = ex.metrics
    items = _summary_items(layout, (cranes, blocks, agvs, tasks), planner, delay_prob, local,
                           m, e)
    items.append((f"files in {out}/", files + ["report.md"]))
    summary = [f"{head}: {', '.join(parts)}" for head, parts in items]
    report = _report_lines(summary, m, e, files, local, time.perf_counter() - t0)
    atomic_write_text(out / "report.md", "\n".join(report))
    files.append("report.md")
    return {
        "summary": summary,
        "summary_items": items,
        "out_dir": str(out),
        "files": files,
        "plan": m,
        "execution": e,
        "solved": bool(m["solved"]),
        "collisions": int(e["collisions"]),
        "wall_time_s": round(time.perf_counter() - t0, 3),
    }
