"""Moving-obstacle commands: ``agvplan simulate`` and ``agvplan scenarios generate`` (issue 4).

``simulate`` writes ``DIR/<scenario name>/trajectory.json`` per scenario (atomically, one file
finished before the next scenario starts) and with ``--gif`` an ``animation.gif``. Exit codes:
0 every AGV reached its goal without collision, 1 some did not, 2 bad input.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated, Any

import typer

from agvplan.cli.core import OneLineErrorCommand, parse_cell, resolve_map, write_text_atomic
from agvplan.errors import InputError

__all__ = ["register"]

scenarios_app = typer.Typer(help="Moving-obstacle scenario files: head-on, side, unreachable-target and random crossings.",
                            no_args_is_help=True)


def _out_dir(out: Path) -> Path:
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} exists and is not a folder")
    if not out.parent.exists():
        raise InputError(f"--out {str(out)!r}: folder {str(out.parent)!r} does not exist")
    out.mkdir(exist_ok=True)
    return out


def _why_not(res: Any, grid: Any) -> str:
    """Why a run did not reach its goal, as `` (reason)`` for the one-line summary."""
    from agvplan.planners.astar import shortest_length

    goal = tuple(res.scenario["goal"])
    if res.metrics.get("global_planner_failed"):
        if shortest_length(grid, tuple(res.scenario["start"]), goal) == float("inf"):
            return f" (goal {goal} cannot be reached from the start on this map)"
        return f" (the global planner {res.scenario.get('planner')} found no path)"
    return f" (stopped at the step limit of {res.scenario.get('max_steps')} steps)"


def simulate_command(
    scenarios: Annotated[list[Path], typer.Argument(help="Scenario YAML files.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs"),
    gif: Annotated[bool, typer.Option(
        "--gif/--no-gif", help="Also write OUT/NAME/animation.gif, the run step by step, "
        "next to each scenario's trajectory.json.")] = False,
    seed: Annotated[int | None, typer.Option("--seed", min=0,
                                             help="Run seed (overrides the file's seed).")] = None,
    sets: Annotated[list[str] | None, typer.Option(
        "--set", help="Override a window or PSO option, SECTION.NAME=VALUE "
        "(window.radius=4, pso.particles=20; see agvplan algos).")] = None,
) -> None:
    """Simulate AGVs among moving obstacles (scroll window + PSO local re-planning).

    Writes OUT/NAME/trajectory.json per scenario (and animation.gif with --gif)."""
    from agvplan.dynamic.config import window_config
    from agvplan.dynamic.scenario import load_scenario
    from agvplan.options import parse_assignments

    overrides = parse_assignments(sets or [])
    unknown = sorted(set(overrides) - {"window", "pso"})
    if unknown:
        raise InputError(f"--set {unknown[0]}.*: simulate takes window.* and pso.* options")
    # validate everything before the first (possibly long) run
    loaded = [load_scenario(p) for p in scenarios]
    for scn in loaded:
        try:
            window_config(overrides, scn.window)
        except InputError as exc:
            raise InputError(f"--set: {exc}") from None
    names = [s.name for s in loaded]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise InputError(f"two scenarios are named {sorted(dup)[0]!r}; set distinct name: keys")
    for n in names:
        if not n or "/" in n or os.sep in n or n in (".", ".."):
            raise InputError(f"scenario name {n!r} cannot be used as a folder name")
    root = _out_dir(out)
    bad = 0
    for scn in loaded:
        res = scn.run(seed=seed, record=gif, sets=overrides)
        d = root / scn.name
        d.mkdir(exist_ok=True)
        write_text_atomic(d / "trajectory.json", json.dumps(res.to_dict(), indent=1) + "\n")
        if gif:
            from agvplan.viz.dynamic import animate

            animate(res, scn.grid, d / "animation.gif")
        m = res.metrics
        ok = res.reached and res.collisions == 0
        bad += not ok
        typer.echo(
            f"{scn.name}: {'reached' if res.reached else 'NOT reached' + _why_not(res, scn.grid)}"
            f" in {res.steps} steps, "
            f"collisions {res.collisions}, waits {m.get('waits', 0)}, local re-plans "
            f"{m.get('local_replans', 0)}, block-and-bypass {m.get('block_bypass', 0)}, "
            f"global re-plans {m.get('global_replans', 0)}, step-asides "
            f"{m.get('step_asides', 0)} -> {d / 'trajectory.json'}")
    raise typer.Exit(1 if bad else 0)


def generate_command(
    kind: Annotated[str, typer.Option(
        "--kind", help="head-on | side | unreachable | random | turning | corners")],
    count: Annotated[int, typer.Option("--count", min=1, max=100000,
                                       help="Number of scenarios.")] = 10,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("scenarios"),
    map_: Annotated[str, typer.Option("--map", help="Map file or built-in map name.")] = "classic",
    seed: Annotated[int, typer.Option("--seed", min=0, help="Generator seed.")] = 0,
    start: Annotated[str | None, typer.Option("--start", help="Fixed AGV start X,Y.")] = None,
    goal: Annotated[str | None, typer.Option("--goal", help="Fixed AGV goal X,Y.")] = None,
    radius: Annotated[int, typer.Option("--radius", min=1, max=50,
                                        help="Window radius R.")] = 3,
) -> None:
    """Write scenario files whose obstacles meet the AGV on its global path (head-on, from the
    side, blocking its local target) or cross at random."""
    from agvplan.api import builtin_maps
    from agvplan.dynamic.generate import ALL_KINDS, generate_scenarios
    from agvplan.dynamic.scenario import dump_scenario

    if kind not in ALL_KINDS:
        raise InputError(f"--kind must be one of {', '.join(ALL_KINDS)}, got {kind!r}")
    grid = resolve_map(map_)
    s = parse_cell(start, "--start") if start is not None else None
    g = parse_cell(goal, "--goal") if goal is not None else None
    root = _out_dir(out)
    if Path(map_).exists():
        p = Path(map_).resolve()
        try:
            ref = {"map": os.path.relpath(p, root.resolve())}
        except ValueError:  # pragma: no cover - another drive on Windows
            ref = {"map": str(p)}
    elif map_ in builtin_maps():
        ref = {"builtin": map_}
    else:  # pragma: no cover - resolve_map raised already
        raise InputError(f"map not found: {map_}")
    docs = generate_scenarios(kind, grid, count, map_ref=ref, seed=seed, start=s, goal=g,
                              radius=radius)
    for doc in docs:
        dump_scenario(doc, root / f"{doc['name']}.yaml")
    typer.echo(f"wrote {len(docs)} {kind} scenarios on {grid.name} to {root}")


def register(app: typer.Typer) -> None:
    """Add ``simulate`` and the ``scenarios`` group."""
    app.command("simulate", cls=OneLineErrorCommand, no_args_is_help=True)(simulate_command)
    scenarios_app.command("generate", cls=OneLineErrorCommand, no_args_is_help=True)(
        generate_command)
    app.add_typer(scenarios_app, name="scenarios")
