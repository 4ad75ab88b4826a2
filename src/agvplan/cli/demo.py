"""``agvplan demo``: the paper's scenario with every registered planner (issue 2, point 6).

The colony comparison lives in :func:`run_colony_demo` so that further demo parts (e.g. the
container terminal) can be added to :func:`demo_command` without touching it.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Annotated

import typer

from agvplan.api import PAPER_GOAL, PAPER_START, builtin_map
from agvplan.errors import InputError
from agvplan.planners.base import registry
from agvplan.result import PlanResult

__all__ = ["comparison_table", "prepare_out_dir", "register", "run_colony_demo"]

#: The paper's settings (SPEC 3): 100 ants, 150 iterations, on the classic 20x20 map.
DEMO_MAP = "classic"
DEMO_ANTS = 100
DEMO_ITERATIONS = 150


def prepare_out_dir(out_dir: str | Path) -> Path:
    """Create ``out_dir`` (and parents) or fail with :class:`InputError` if it is a file."""
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise InputError(f"--out {str(p)!r} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {str(p)!r}: cannot create folder ({exc.strerror})") from None
    return p


def _planner_order() -> list[str]:
    names = sorted(registry())
    return (["astar"] if "astar" in names else []) + [n for n in names if n != "astar"]


def run_colony_demo(out_dir: str | Path, *, seed: int = 0) -> list[PlanResult]:
    """Plan the paper's scenario with every registered planner, A* first.

    The classic 20x20 map, paper start (1, 19) -> goal (19, 1) (cells (0, 1) -> (18, 19)),
    100 ants and 150 iterations where a planner takes them. Writes ``out_dir/demo.png`` (all
    paths on the map) and ``out_dir/demo.json`` (the list of plan JSONs), both atomically.

    Returns
    -------
    list of PlanResult
        In the order planned.
    """
    from agvplan.cli.core import write_text_atomic
    from agvplan.viz.plot import plot_paths

    out = prepare_out_dir(out_dir)
    grid = builtin_map(DEMO_MAP)
    start, goal = grid.from_paper(*PAPER_START), grid.from_paper(*PAPER_GOAL)
    reg = registry()
    results = []
    for name in _planner_order():
        fields = reg[name].Params.model_fields
        params = {k: v for k, v in (("ants", DEMO_ANTS), ("iterations", DEMO_ITERATIONS))
                  if k in fields}
        results.append(reg[name](**params).plan(grid, start, goal, seed=seed))
    write_text_atomic(out / "demo.json", json.dumps([r.to_dict() for r in results], indent=1))
    paths = {}
    for r in results:
        label = f"{r.algorithm}: {r.status.value}"
        if r.path:
            label = f"{r.algorithm}: L={r.length:.2f}, {r.turns} turns"
        paths[label] = r.path
    plot_paths(
        grid, paths, out / "demo.png",
        f"Paper scenario on {grid.name}: {DEMO_ANTS} ants, {DEMO_ITERATIONS} iterations, "
        f"seed {seed}",
        start=start, goal=goal,
    )
    return results


def comparison_table(results: list[PlanResult], title: str | None = None):  # -> rich Table
    """A rich table: algorithm, status, length, optimum, gap %, turns, I_conv, arrival, time."""
    from rich import box
    from rich.table import Table

    from agvplan.cli.core import pct

    table = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True)
    for col in ("algorithm", "status", "length", "optimum", "gap %", "turns", "I_conv",
                "arrive %", "ms"):
        left = col in ("algorithm", "status")
        table.add_column(col, justify="left" if left else "right", no_wrap=True)

    def f(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    for r in results:
        rates = [a for a in r.history.get("arrival_rate", []) if a is not None]
        arrival = 100 * statistics.fmean(rates) if rates else None
        table.add_row(
            r.algorithm, r.status.value, f(r.length, ".2f"), f(r.optimal_length, ".2f"),
            "-" if r.gap is None else pct(r.gap), f(r.turns, "d"),
            f(r.best_iteration, "d"), f(arrival, ".1f"), f(1000 * r.runtime_s, ".1f"),
        )
    return table


def demo_command(
    out: Annotated[
        Path,
        typer.Option("--out", "-o", metavar="DIR",
                     help="Folder for demo.png and demo.json (created if missing)."),
    ] = Path("agvplan-demo"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of every planner run.")] = 0,
    terminal: Annotated[
        bool,
        typer.Option("--terminal/--no-terminal",
                     help="Also run the container-terminal fleet demo (ITW + execution)."),
    ] = True,
) -> None:
    """Plan the paper's scenario with every algorithm, then run a small container terminal.

    Part 1: the classic 20x20 map shipped with agvplan, paper start (1,19) -> goal (19,1),
    100 ants, 150 iterations, every planner; prints a comparison and writes demo.png and
    demo.json. 'arrive %' is the mean share of ants reaching the goal per iteration; I_conv
    is the first iteration that found the final best path (SPEC 9).

    Part 2 (--terminal, default): a generated automated container terminal, a handful of AGVs
    serving quay cranes and yard blocks, ITW planning with time windows, execution with random
    delays and two manned vehicles crossing the apron; writes the schedule, fleet.gif,
    terminal.png and report.md. Exit code 1 if an AGV does not arrive or anything collides.
    """
    from rich.console import Console

    results = run_colony_demo(out, seed=seed)
    console = Console()
    console.print(comparison_table(results, "Paper scenario (classic 20x20, (1,19) -> (19,1))"))
    console.print(f"wrote {out / 'demo.png'} and {out / 'demo.json'}", highlight=False)
    if not terminal:
        return
    from agvplan.cli.terminal_demo import run_terminal_demo

    console.print("\n[bold]Container terminal: many AGVs with time windows[/bold]")
    d = run_terminal_demo(out, seed=seed)
    console.print("\n".join(d["summary"]), highlight=False)
    if not d["solved"] or d["collisions"]:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``demo`` to the ``agvplan`` app."""
    from agvplan.cli.core import OneLineErrorCommand

    app.command("demo", cls=OneLineErrorCommand)(demo_command)
