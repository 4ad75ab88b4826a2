"""``agvplan demo``: the paper's scenario with every registered planner, then a small terminal.

The colony comparison lives in :func:`run_colony_demo` so that further demo parts (e.g. the
container terminal) can be added to :func:`demo_command` without touching it. Every planner
runs once untimed first (:func:`warm_up`), so the table shows planning time, not the numba
kernels' first compilation; while anything compiles, :class:`CompileNotice` says so on stderr.
"""

from __future__ import annotations

import json
import shutil
import statistics
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, TextIO

import typer
from numba.core import event as numba_event

from agvplan.api import PAPER_GOAL, PAPER_START, builtin_map
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.planners.base import Planner, registry
from agvplan.result import PlanResult

__all__ = [
    "COMPILE_NOTICE",
    "CompileNotice",
    "comparison_table",
    "compile_notice",
    "prepare_out_dir",
    "register",
    "run_colony_demo",
    "warm_up",
]

Cell = tuple[int, int]

#: The paper's settings: 100 ants, 150 iterations, on the classic 20x20 map.
DEMO_MAP = "classic"
DEMO_ANTS = 100
DEMO_ITERATIONS = 150

#: Printed on stderr when the first numba kernel of a run starts compiling.
COMPILE_NOTICE = "agvplan: compiling the numba kernels once (about a minute; cached afterwards)..."


class CompileNotice(numba_event.Listener):
    """A listener for numba's ``numba:compile`` events: prints :data:`COMPILE_NOTICE` once, as
    soon as a compilation has run for ``delay_s`` (loads from numba's on-disk cache are not
    compilations, and a trivial re-typing that ends sooner stays silent too), and counts the
    kernels compiled and the seconds spent.
    """

    def __init__(self, stream: TextIO | None = None, delay_s: float = 0.5) -> None:
        self.stream = stream
        self.delay_s = delay_s
        self.compiled = 0
        self.seconds = 0.0
        self.announced = False
        self._depth = 0  # kernels compile their callees inside their own compilation
        self._t0 = 0.0
        self._timer: threading.Timer | None = None

    def _announce(self) -> None:
        if not self.announced:
            self.announced = True
            print(COMPILE_NOTICE, file=self.stream or sys.stderr, flush=True)

    def on_start(self, event: Any) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
            if self.delay_s <= 0:
                self._announce()
            else:
                self._timer = threading.Timer(self.delay_s, self._announce)
                self._timer.daemon = True
                self._timer.start()
        self.compiled += 1
        self._depth += 1

    def on_end(self, event: Any) -> None:
        self._depth -= 1
        if self._depth == 0:
            if self._timer is not None:
                self._timer.cancel()
            self.seconds += time.perf_counter() - self._t0


@contextmanager
def compile_notice(
    stream: TextIO | None = None, delay_s: float = 0.5
) -> Iterator[CompileNotice]:
    """Within the block, say on ``stream`` (default stderr) when numba is compiling."""
    notice = CompileNotice(stream, delay_s)
    with numba_event.install_listener("numba:compile", notice):
        yield notice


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


def warm_up(
    planners: Sequence[Planner], grid: GridMap, start: Cell, goal: Cell, *, seed: int = 0
) -> dict[str, float]:
    """Run each planner once on the demo's own problem, untimed by the demo's table.

    A planner's first call compiles (or loads from numba's cache) every kernel it uses; the
    same call again runs them only. Returns the seconds of each warm-up run, by planner name.
    """
    seconds = {}
    for planner in planners:
        t0 = time.perf_counter()
        planner.plan(grid, start, goal, seed=seed)
        seconds[planner.name] = time.perf_counter() - t0
    return seconds


def run_colony_demo(
    out_dir: str | Path, *, seed: int = 0, warm: dict[str, float] | None = None
) -> list[PlanResult]:
    """Plan the paper's scenario with every registered planner, A* first.

    The classic 20x20 map, paper start (1, 19) -> goal (19, 1) (cells (0, 1) -> (18, 19)),
    100 ants and 150 iterations where a planner takes them. Each planner first runs once as a
    warm-up (:func:`warm_up`; its seconds go into ``warm`` when given), so the results' run
    times exclude kernel compilation. Writes ``out_dir/demo.png`` (all paths on the map, A* on
    top) and ``out_dir/demo.json`` (the list of plan JSONs), both atomically.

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
    planners = []
    for name in _planner_order():
        fields = reg[name].Params.model_fields
        params = {k: v for k, v in (("ants", DEMO_ANTS), ("iterations", DEMO_ITERATIONS))
                  if k in fields}
        planners.append(reg[name](**params))
    seconds = warm_up(planners, grid, start, goal, seed=seed)
    if warm is not None:
        warm.update(seconds)
    results = [p.plan(grid, start, goal, seed=seed) for p in planners]
    write_text_atomic(out / "demo.json", json.dumps([r.to_dict() for r in results], indent=1))
    paths = {}
    for r in results:
        label = f"{r.algorithm}: {r.status.value}"
        if r.path:
            label = f"{r.algorithm}: L={r.length:.2f}, {r.turns} turns"
        paths[label] = r.path
    reference = next((lab for lab, r in zip(paths, results, strict=True)
                      if r.algorithm == "astar"), None)
    plot_paths(
        grid, paths, out / "demo.png",
        f"Paper scenario on {grid.name}: {DEMO_ANTS} ants, {DEMO_ITERATIONS} iterations, "
        f"seed {seed}",
        start=start, goal=goal, reference=reference,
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
    gif: Annotated[
        bool,
        typer.Option("--gif/--no-gif",
                     help="With --terminal: also write OUT/fleet.gif, the executed schedule "
                     "step by step."),
    ] = True,
) -> None:
    """Plan the paper's scenario with every algorithm, then run a small container terminal.

    Part 1: the classic 20x20 map shipped with agvplan, paper start (1,19) -> goal (19,1),
    100 ants, 150 iterations, every planner; prints a comparison and writes demo.png and
    demo.json. 'arrive %' is the mean share of ants reaching the goal per iteration; I_conv
    is the first iteration that found the final best path.

    Part 2 (--terminal, default): a generated automated container terminal, a handful of AGVs
    serving quay cranes and yard blocks, ITW planning with time windows, execution with random
    delays and two manned vehicles crossing the apron; writes the schedule, fleet.gif,
    terminal.png and report.md. Exit code 1 if an AGV does not arrive or anything collides.
    """
    from rich.console import Console

    from agvplan.cli.terminal_demo import wrap_items

    width = max(40, shutil.get_terminal_size().columns - 1)
    console = Console(width=width + 1)
    with compile_notice() as notice:
        results = run_colony_demo(out, seed=seed)
        console.print(comparison_table(results, "Paper scenario (classic 20x20, (1,19) -> "
                                                "(19,1)); ms without compilation"))
        for line in wrap_items(f"wrote {out}/", ["demo.png", "demo.json"], width):
            console.print(line, highlight=False, markup=False)
        if terminal:
            from agvplan.cli.terminal_demo import run_terminal_demo

            console.print("\n[bold]Container terminal: many AGVs with time windows[/bold]")
            d = run_terminal_demo(out, seed=seed, gif=gif)
            for head, phrases in d["summary_items"]:
                for line in wrap_items(head, phrases, width):
                    console.print(line, highlight=False, markup=False)
    if notice.announced:
        print(f"agvplan: compiled {notice.compiled} kernels in {notice.seconds:.0f} s "
              "(cached for the next runs)", file=sys.stderr)
    if terminal and (not d["solved"] or d["collisions"]):
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``demo`` to the ``agvplan`` app."""
    from agvplan.cli.core import OneLineErrorCommand

    app.command("demo", cls=OneLineErrorCommand)(demo_command)
