"""Core commands: ``agvplan plan``, ``agvplan scen`` and ``agvplan algos`` (issue 2, point 6).

Thin wrappers over the public API: every bad input raises :class:`~agvplan.errors.InputError`,
which :func:`agvplan.cli.main` prints as one line with exit code 2. Exit codes of ``plan``:
0 solved, 1 no path or timeout, 2 bad input.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import click
import typer
from typer.core import TyperCommand

from agvplan.api import algorithms, builtin_maps, load_map
from agvplan.api import resolve_map as api_resolve_map
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.io.atomic import atomic_write_text as write_text_atomic
from agvplan.planners.base import get_planner, make_planner
from agvplan.result import PlanResult, Status

if TYPE_CHECKING:  # the click that typer vendors: its commands get its contexts
    from typer._click import Context

__all__ = [
    "OneLineErrorCommand",
    "parse_cell",
    "parse_rows",
    "parse_set",
    "parse_value",
    "register",
    "resolve_map",
    "write_text_atomic",
]

# ---------------------------------------------------------------------------- usage errors

try:  # typer >= 0.2x vendors its own click; its exceptions are not click's
    from typer._click import exceptions as _click_exc
except ImportError:  # pragma: no cover - typer on top of the click package
    import click.exceptions as _click_exc  # type: ignore[no-redef]

_USAGE_ERRORS: tuple[type[_click_exc.UsageError | click.UsageError], ...] = tuple(
    {_click_exc.UsageError, click.exceptions.UsageError}
)
_NO_ARGS: tuple[type[Exception], ...] = tuple(
    e for e in (getattr(_click_exc, "NoArgsIsHelpError", None),
                getattr(click.exceptions, "NoArgsIsHelpError", None)) if e is not None
)


class OneLineErrorCommand(TyperCommand):
    """A typer command whose usage errors (unknown option, missing or malformed value) raise
    :class:`InputError`, so :func:`agvplan.cli.main` prints one line and exits with code 2.
    Without arguments it prints its help and exits with 0."""

    def parse_args(self, ctx: Context, args: list[str]) -> list[str]:
        try:
            return super().parse_args(ctx, args)
        except Exception as exc:
            if _NO_ARGS and isinstance(exc, _NO_ARGS):  # typer has printed the help already
                raise typer.Exit(0) from None
            if isinstance(exc, _USAGE_ERRORS):
                msg = " ".join(exc.format_message().split())
                raise InputError(f"{msg} (see '{ctx.command_path} --help')") from None
            raise


# ---------------------------------------------------------------------------- parsing helpers

_CELL_RE = re.compile(r"^\s*[\(\[]?\s*(-?\d+)\s*,\s*(-?\d+)\s*[\)\]]?\s*$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def parse_cell(text: str, option: str) -> tuple[int, int]:
    """Parse ``"X,Y"`` (two integers) given to ``option``; :class:`InputError` otherwise."""
    m = _CELL_RE.match(text or "")
    if m is None:
        raise InputError(f"{option} must be X,Y with two integers, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def parse_value(text: str) -> Any:
    """A ``--set`` value: int, float, ``true``/``false``, ``none``/``null`` (None) or a string."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return text
    if not math.isfinite(value):
        raise InputError(f"--set value must be finite, got {text!r}")
    return value


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """Parse repeated ``--set NAME=VALUE`` options into planner parameters."""
    params: dict[str, Any] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not _NAME_RE.match(name):
            raise InputError(f"--set expects NAME=VALUE, got {item!r}")
        if name in params:
            raise InputError(f"--set {name} given twice")
        params[name] = parse_value(value)
    return params


def parse_rows(text: str | None, n_rows: int) -> range:
    """Parse ``--rows A:B`` (0-based, half-open, ``A:`` and ``:B`` allowed) against ``n_rows`` rows.

    ``B`` past the end is clipped, as in a Python slice; an empty selection is an error.
    """
    if text is None:
        return range(n_rows)
    m = re.match(r"^\s*(\d*)\s*:\s*(\d*)\s*$", text)
    if m is None:
        raise InputError(
            f"--rows must be A:B with non-negative integers (A: and :B allowed), got {text!r}"
        )
    a = int(m.group(1)) if m.group(1) else 0
    b = int(m.group(2)) if m.group(2) else n_rows
    if a > b:
        raise InputError(f"--rows {text}: start {a} is after end {b}")
    if a >= n_rows or a == b:
        raise InputError(f"--rows {text} selects no rows (the scen file has {n_rows} data rows)")
    return range(a, min(b, n_rows))


def resolve_map(spec: str, *, connectivity: int = 8, corner_cutting: bool = False) -> GridMap:
    """A map file path, ``builtin:NAME`` or the name of a built-in map (``classic``, ...)."""
    return api_resolve_map(spec, connectivity=connectivity, corner_cutting=corner_cutting)


def _check_out_path(path: Path, option: str) -> Path:
    if path.is_dir():
        raise InputError(f"{option} {str(path)!r} is a directory")
    if not path.parent.is_dir():
        raise InputError(f"{option} {str(path)!r}: folder {str(path.parent)!r} does not exist")
    return path


def _resolve_endpoint(grid: GridMap, text: str, what: str, paper: bool) -> tuple[int, int]:
    """``--start``/``--goal`` as a MovingAI cell, converting paper coordinates when asked."""
    x, y = parse_cell(text, f"--{what}")
    if not paper:
        return grid.check_cell((x, y), what)
    if not (1 <= x <= grid.width and 1 <= y <= grid.height):
        raise InputError(
            f"{what} ({x}, {y}) in paper coordinates is outside 1..{grid.width} x 1..{grid.height} "
            f"of map {grid.name!r}"
        )
    cx, cy = grid.from_paper(x, y)
    if not grid.is_free(cx, cy):
        raise InputError(
            f"{what} ({x}, {y}) in paper coordinates (cell ({cx}, {cy})) is on an obstacle of "
            f"map {grid.name!r}"
        )
    return cx, cy


def _fmt(v: float | None, spec: str = ".4f") -> str:
    return "-" if v is None else format(v, spec)


def pct(ratio: float) -> str:
    """``ratio`` as a percentage with two decimals (rounding noise such as -1e-16 shows as 0.00)."""
    return f"{round(100 * ratio, 2) + 0.0:.2f}"


def summary_line(result: PlanResult) -> str:
    """The short human summary of one run (status, length, optimum, gap, turns, I_conv, time)."""
    gap = "-" if result.gap is None else f"{pct(result.gap)} %"
    conv = "-" if result.best_iteration is None else f"{result.best_iteration}"
    if result.iterations is not None and result.best_iteration is not None:
        conv += f"/{result.iterations}"
    return (
        f"{result.status.value}: {result.algorithm} on {result.map} "
        f"{tuple(result.start)} -> {tuple(result.goal)}\n"
        f"length {_fmt(result.length)}  optimum {_fmt(result.optimal_length)}  gap {gap}  "
        f"turns {'-' if result.turns is None else result.turns}  I_conv {conv}  "
        f"time {1000 * result.runtime_s:.1f} ms"
    )


# ---------------------------------------------------------------------------- option types

_MAP_HELP = (
    "Map: a MovingAI .map, a 0/1 text matrix, a .npy array or a black/white PNG file, or the "
    "name of a built-in map ({})."
)
AlgoOpt = Annotated[
    str, typer.Option("--algo", "-a", help="Planner name (see `agvplan algos`).")
]
SeedOpt = Annotated[
    int, typer.Option("--seed", help="Seed of the run's random generator (same seed, same result).")
]
SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="NAME=VALUE",
        help="Planner parameter, repeatable (see `agvplan algos`). VALUE is read as an int, "
        "float, true/false, none/null, or else a string. Unknown names are rejected.",
    ),
]
ConnOpt = Annotated[
    int,
    typer.Option(
        "--connectivity", metavar="4|8",
        help="8: king moves (costs 1 and sqrt 2); 4: orthogonal moves only.",
    ),
]
CornerOpt = Annotated[
    bool,
    typer.Option(
        "--corner-cutting/--no-corner-cutting",
        help="Allow a diagonal move past a blocked orthogonal neighbour (default: not allowed).",
    ),
]


def _params(ants: int | None, iterations: int | None, sets: list[str] | None) -> dict[str, Any]:
    params = parse_set(sets)
    for name, value in (("ants", ants), ("iterations", iterations)):
        if value is not None:
            if name in params:
                raise InputError(f"--{name} and --set {name}= both given")
            params[name] = value
    return params


# ---------------------------------------------------------------------------- plan


@contextlib.contextmanager
def colony_progress(label: str, delay: float = 1.0) -> Iterator[None]:
    """A rich progress bar on stderr (iteration, best length so far) for colony runs that last
    longer than ``delay`` seconds; nothing when stderr is not a terminal."""
    import sys
    import time

    from agvplan.planners.aco.colony import progress_reporter

    if not sys.stderr.isatty():
        yield
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    t0 = time.perf_counter()
    bar: dict[str, Any] = {}

    def report(done: int, total: int, best: float) -> None:
        if "progress" not in bar:
            if time.perf_counter() - t0 < delay:
                return
            progress = Progress(
                TextColumn(f"{label} iteration"), MofNCompleteColumn(), BarColumn(),
                TextColumn("best {task.fields[best]}"), TimeElapsedColumn(),
                console=Console(stderr=True), transient=True,
            )
            progress.start()
            bar["progress"] = progress
            bar["task"] = progress.add_task(label, total=total, best="-")
        text = f"{best:.4f}" if math.isfinite(best) else "- (no ant arrived yet)"
        bar["progress"].update(bar["task"], completed=done, best=text)

    try:
        with progress_reporter(report):
            yield
    finally:
        if "progress" in bar:
            bar["progress"].stop()



def plan_command(
    map_: Annotated[
        str, typer.Argument(metavar="MAP", help=_MAP_HELP.format(", ".join(builtin_maps())))
    ],
    start: Annotated[
        str, typer.Option("--start", "-s", metavar="X,Y", help="Start cell x,y (x column, y row).")
    ],
    goal: Annotated[
        str, typer.Option("--goal", "-g", metavar="X,Y", help="Goal cell x,y (x column, y row).")
    ],
    algo: Annotated[
        str,
        typer.Option(
            "--algo", "-a",
            help="Planner name (see `agvplan algos`). Default: iaca-adpa+, the colony that "
            "reliably finds the optimum; the paper's method is --algo iaca-adpa.",
        ),
    ] = "iaca-adpa+",
    seed: SeedOpt = 0,
    ants: Annotated[
        int | None, typer.Option("--ants", help="Ants per iteration (colony planners).")
    ] = None,
    iterations: Annotated[
        int | None, typer.Option("--iterations", help="Number of iterations (colony planners).")
    ] = None,
    sets: SetOpt = None,
    paper_coords: Annotated[
        bool,
        typer.Option(
            "--paper-coords",
            help="Read --start/--goal as the paper's coordinates: 1-based, x right, y UP "
            "(the paper's scenario is --start 1,19 --goal 19,1).",
        ),
    ] = False,
    json_out: Annotated[
        str | None,
        typer.Option(
            "--json", metavar="PATH|-",
            help="Write the plan JSON to PATH (atomically), or print only the JSON to stdout "
            "with '-'.",
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot", metavar="PATH.png", help="Draw the map, the path, start and goal to an image."
        ),
    ] = None,
    connectivity: ConnOpt = 8,
    corner_cutting: CornerOpt = False,
) -> None:
    """Plan one path on a map and print a short summary.

    Coordinates are MovingAI's (x = column, y = row from the top, 0-based) unless
    --paper-coords is given. Exit code 0: solved; 1: no path or timeout; 2: bad input.

    A colony run that takes more than about a second shows a progress bar on stderr (when
    stderr is a terminal); Ctrl-C stops it (exit code 130).

    Example: agvplan plan classic --start 1,19 --goal 19,1 --paper-coords --algo iaca-adpa
    """
    planner = make_planner(algo, **_params(ants, iterations, sets))
    to_stdout = json_out == "-"
    json_path = None if json_out in (None, "-") else _check_out_path(Path(json_out), "--json")
    if plot is not None:
        from agvplan.viz.plot import check_figure_path

        check_figure_path(plot)
    grid = resolve_map(map_, connectivity=connectivity, corner_cutting=corner_cutting)
    s = _resolve_endpoint(grid, start, "start", paper_coords)
    g = _resolve_endpoint(grid, goal, "goal", paper_coords)
    with colony_progress(algo):
        result = planner.plan(grid, s, g, seed=seed)
    text = json.dumps(result.to_dict())
    notes = []
    if json_path is not None:
        write_text_atomic(json_path, text + "\n")
        notes.append(f"wrote {json_path}")
    if plot is not None:
        from agvplan.viz.plot import plot_plan

        plot_plan(result, grid, plot)
        notes.append(f"wrote {plot}")
    if to_stdout:
        typer.echo(text)
    else:
        typer.echo(summary_line(result))
        for note in notes:
            typer.echo(note)
    if result.status is Status.TIMEOUT and "timeout_reason" in result.extra:
        typer.echo(
            f"agvplan: {result.extra['timeout_reason']} (set parameters with --set NAME=VALUE, "
            "the planner with --algo)",
            err=True,
        )
    if result.status is not Status.SOLVED:
        raise typer.Exit(1)


# ---------------------------------------------------------------------------- scen


def _scen_grid(
    scen_file: Path, map_name: str, cache: dict[str, GridMap], moves: dict[str, Any]
) -> GridMap:
    if map_name not in cache:
        folder = scen_file.parent
        candidates = [folder / map_name, folder / Path(map_name).name]
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            raise InputError(
                f"{scen_file}: map {map_name!r} not found next to the scen file; give --map"
            )
        cache[map_name] = load_map(found, **moves)
    return cache[map_name]


def scen_command(
    scen_file: Annotated[
        Path, typer.Argument(metavar="SCEN_FILE", help="A MovingAI .scen file (version 1).")
    ],
    out: Annotated[
        Path,
        typer.Option(
            "--out", "-o", metavar="FILE.jsonl",
            help="Output: one JSON object per row (the plan JSON plus 'row', 'scen_optimal' and "
            "'code_version', and 'error' for invalid rows), flushed to disk after every row.",
        ),
    ],
    map_: Annotated[
        str | None,
        typer.Option(
            "--map", metavar="MAP",
            help="Map file or built-in map name; default: the scen's map column, resolved "
            "relative to the scen file's folder.",
        ),
    ] = None,
    algo: AlgoOpt = "iaca-adpa+",
    rows: Annotated[
        str | None,
        typer.Option(
            "--rows", metavar="A:B",
            help="Data rows to run: a 0-based half-open slice, e.g. 0:10, 100: or :50 "
            "(default: all).",
        ),
    ] = None,
    seed: SeedOpt = 0,
    sets: SetOpt = None,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Keep the rows already in FILE.jsonl (same algorithm, params and seed) and run "
            "only the missing ones; without it FILE.jsonl is overwritten.",
        ),
    ] = False,
    connectivity: ConnOpt = 8,
    corner_cutting: CornerOpt = False,
) -> None:
    """Run rows of a MovingAI .scen file; one JSON line per row, written as each row finishes.

    Rows whose start or goal is off the map or blocked are written with status "invalid". Every
    row uses the same --seed. An interrupted run keeps every finished row (see --resume).
    The rows are also kept in FILE.jsonl.store/, the results store the JSONL is exported from.
    A progress bar is shown on stderr and a summary (rows, solved, mean gap) at the end.

    Example: agvplan scen arena.map.scen --algo astar --rows 0:100 --out arena.jsonl
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    scen_rows = read_scen(scen_file)
    if not scen_rows:
        raise InputError(f"{scen_file}: no data rows")
    planner = make_planner(algo, **parse_set(sets))
    selected = [scen_rows[i] for i in parse_rows(rows, len(scen_rows))]
    _check_out_path(out, "--out")
    moves: dict[str, Any] = {"connectivity": connectivity, "corner_cutting": corner_cutting}
    cache: dict[str, GridMap] = {}
    fixed = None if map_ is None else resolve_map(map_, **moves)
    grids = []
    for r in selected:  # resolve and check every map before any work
        grid = fixed if fixed is not None else _scen_grid(scen_file, r.map_name, cache, moves)
        if (grid.width, grid.height) != (r.map_width, r.map_height):
            raise InputError(
                f"{scen_file}: row {r.row} expects a {r.map_width}x{r.map_height} map, "
                f"{grid.name!r} is {grid.width}x{grid.height} (scaling is not supported)"
            )
        grids.append(grid)
    from agvplan.bench.spec import code_version
    from agvplan.experiments import scen as bench_scen

    version = code_version(planner.name)
    params = json.loads(json.dumps(planner.params.model_dump()))
    lines = bench_scen.export_lines(out) if resume else []
    if resume and not lines and out.exists() and out.stat().st_size:
        raise InputError(f"{out}: no results store beside it ({bench_scen.store_dir(out)}); "
                         "cannot --resume")
    settings = {"algorithm": planner.name, "params": params, "seed": seed, **moves}
    done = bench_scen.check_records(out, lines, settings, version)
    todo = [(r, g) for r, g in zip(selected, grids, strict=True) if r.row not in done]
    exp = bench_scen.scen_experiment(scen_file.name, [r for r, _ in todo], [g for _, g in todo],
                                     planner.name, params, seed, version)
    counts = {s.value: 0 for s in Status}
    gaps: list[float] = []
    skipped = len(selected) - len(todo)
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=Console(stderr=True),
    ) as progress:
        task = progress.add_task(f"{algo} on {scen_file.name}", total=len(selected))
        progress.advance(task, skipped)

        def count(rec: dict[str, Any]) -> None:
            counts[rec["status"]] += 1
            if rec["gap"] is not None:
                gaps.append(rec["gap"])
            progress.advance(task)

        bench_scen.run_scen(exp, out, lines, count)
    ran = sum(counts.values())
    mean_gap = f"{pct(sum(gaps) / len(gaps))} %" if gaps else "-"
    typer.echo(
        f"{ran} rows run ({skipped} already done), solved {counts['solved']}, "
        f"no_path {counts['no_path']}, timeout {counts['timeout']}, invalid {counts['invalid']}, "
        f"mean gap {mean_gap}; wrote {out}"
    )


def read_scen(path: Path) -> list[Any]:
    """:func:`agvplan.io.read_scen` with a clear error for a missing path."""
    from agvplan.io import read_scen as _read

    if not path.exists():
        raise InputError(f"scen file not found: {path}")
    return _read(path)


# ---------------------------------------------------------------------------- algos


def _type_name(cls_name: str, pname: str, fallback: str) -> str:
    field = get_planner(cls_name).Params.model_fields[pname]
    ann = field.annotation
    if typing.get_origin(ann) is typing.Literal:
        return "|".join(str(a) for a in typing.get_args(ann))
    return fallback


def algos_command(
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the list as JSON instead of a table.")
    ] = False,
    options: Annotated[
        bool, typer.Option("--options", help="With --json: print the option records instead.")
    ] = False,
) -> None:
    """List the registered planners and the option records (window, pso, execution, ...)
    with their parameters, defaults and help."""
    from agvplan.catalog import describe_records

    infos = algorithms()
    records = describe_records()
    if as_json:
        infos = records if options else infos
        typer.echo(json.dumps(infos, indent=2, default=str))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console()
    for info in infos:
        console.print(f"[bold]{info['name']}[/bold]  {info['description']}", highlight=False)
        if not info["params"]:
            console.print("  (no parameters)")
            continue
        table = Table(show_header=True, header_style="dim", box=None, pad_edge=False)
        table.add_column("  parameter", no_wrap=True)
        table.add_column("type", no_wrap=True)
        table.add_column("default", no_wrap=True)
        table.add_column("help")
        for p in info["params"]:
            table.add_row(
                f"  {p['name']}", _type_name(info["name"], p["name"], p["type"]),
                repr(p["default"]), p["help"],
            )
        console.print(table)
    console.print("\n[bold]Option records[/bold]  (YAML section SECTION:, --set SECTION.NAME=VALUE)")
    for rec in records:
        console.print(f"[bold]{rec['name']}[/bold]  {rec['description']}", highlight=False)
        table = Table(show_header=True, header_style="dim", box=None, pad_edge=False)
        for col in ("  option", "type", "default"):
            table.add_column(col, no_wrap=True)
        table.add_column("help")
        for p in rec["params"]:
            table.add_row(f"  {rec['name']}.{p['name']}", p["type"], str(p["default"]), p["help"])
        console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``plan``, ``scen`` and ``algos`` to the ``agvplan`` app."""
    app.command("plan", cls=OneLineErrorCommand, no_args_is_help=True)(plan_command)
    app.command("scen", cls=OneLineErrorCommand, no_args_is_help=True)(scen_command)
    app.command("algos", cls=OneLineErrorCommand)(algos_command)
