"""``agvplan lifelong``: a LoRR problem in agvplan's own unit-step simulator (issue 13).

Also holds the lifelong variant of ``agvplan terminal`` (``--lifelong``), dispatched from
:func:`agvplan.cli.fleet.terminal_command` to :func:`terminal_lifelong`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from agvplan.errors import InputError

__all__ = ["lifelong_command", "register", "terminal_lifelong"]


def _options(assigner: str | None, rotation: bool | None, delays: bool | None, seed: int,
             sets: list[str] | None):
    from agvplan.lifelong.engine import LifelongOptions
    from agvplan.options import build_options, parse_assignments

    parsed = parse_assignments(sets or [])
    unknown = set(parsed) - {"lifelong"}
    if unknown:
        raise InputError(f"unknown option section {sorted(unknown)[0]!r} (expected lifelong)")
    cli: dict = {"seed": seed}
    if assigner is not None:
        cli["assigner"] = assigner
    if rotation is not None:
        cli["rotation"] = rotation
    if delays is not None:
        cli["delays"] = delays
    return build_options(LifelongOptions, "lifelong", parsed.get("lifelong"), cli)


def lifelong_command(
    problem: Annotated[Path, typer.Argument(help="LoRR problem JSON")],
    steps: Annotated[int, typer.Option("--steps", help="unit steps to simulate")] = 1000,
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("lifelong"),
    assigner: Annotated[str | None, typer.Option(help="matching (default) or greedy")] = None,
    rotation: Annotated[bool | None, typer.Option(
        "--rotation/--no-rotation", help="MAPF_T turns (default on, as LoRR)")] = None,
    delays: Annotated[bool | None, typer.Option(
        "--delays/--no-delays", help="draw the problem's delays (default on)")] = None,
    seed: Annotated[int, typer.Option(help="seed of the run")] = 0,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="lifelong.NAME=VALUE (repeat)")] = None,
    segment: Annotated[int, typer.Option(help="steps per segment of the path strings")] = 1000,
) -> None:
    """Run a LoRR problem for --steps unit steps and write DIR/output.json (LoRR output keys)."""
    from rich.progress import Progress

    from agvplan.io.atomic import atomic_write_text
    from agvplan.lifelong.engine import run_lifelong
    from agvplan.lifelong.output import output_json
    from agvplan.lifelong.problem import read_problem

    if steps < 1:
        raise InputError(f"--steps must be at least 1, got {steps}")
    if segment < 1:
        raise InputError(f"--segment must be at least 1, got {segment}")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    opts = _options(assigner, rotation, delays, seed, set_)
    prob = read_problem(problem)
    with Progress(transient=True) as bar:
        job = bar.add_task(f"{prob.name}: {prob.team_size} agents", total=steps)
        run = run_lifelong(prob, steps, opts, on_step=lambda t: bar.update(job, completed=t))
    out.mkdir(parents=True, exist_ok=True)
    target = atomic_write_text(out / "output.json", json.dumps(output_json(run, segment)))
    typer.echo(f"{prob.name}: {run.finished} tasks finished in {run.steps} steps by "
               f"{prob.team_size} agents ({opts.assigner}, rotation {'on' if opts.rotation else 'off'}), "
               f"sum of costs {run.cost}")
    typer.echo(f"wrote {target}")
    if run.interrupted:
        typer.echo(f"stopped after {run.steps} steps; output.json holds them", err=True)
        raise typer.Exit(130)


def terminal_lifelong(hours: float, agvs: str, out: Path, seeds: int, cranes: int, blocks: int,
                      gif: bool) -> None:
    """``agvplan terminal --lifelong``: the terminal run for ``hours`` per fleet size and seed;
    writes ``throughput.csv``, ``throughput.png``, ``summary.json`` and (``gif``)
    ``terminal.gif``."""
    from agvplan.fleet.terminal import make_terminal
    from agvplan.io.atomic import atomic_write_text
    from agvplan.lifelong.terminal import TerminalOptions, run_terminal, sweep
    from agvplan.viz.lifelong import animate_terminal, plot_throughput

    try:
        sizes = [int(v) for v in agvs.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--agvs expects comma-separated counts, got {agvs!r}") from None
    if not sizes or min(sizes) < 1:
        raise InputError(f"--agvs expects positive counts, got {agvs!r}")
    if hours <= 0:
        raise InputError(f"--hours must be positive, got {hours}")
    if seeds < 1:
        raise InputError(f"--seeds must be at least 1, got {seeds}")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    opts = TerminalOptions(hours=hours, cranes=cranes, blocks=blocks)
    layout = make_terminal(cranes, blocks, buffer_lanes=3, connectivity=4)
    if max(sizes) > len(layout.depots):
        raise InputError(f"{max(sizes)} AGVs need as many depots; this terminal has {len(layout.depots)}")
    out.mkdir(parents=True, exist_ok=True)
    rows = sweep(opts, sizes, seeds, progress=lambda msg: typer.echo(msg, err=True),
                 csv_path=out / "throughput.csv")
    ceiling = 3600.0 / (opts.qc_restore_s + opts.qc_move_s)
    plot_throughput(rows, out / "throughput.png", cranes, ceiling)
    written = ["throughput.csv", "throughput.png"]
    mean = {n: sum(r.moves_per_qc_hour for r in rows if r.agvs == n) / seeds for n in sizes}
    best = max(sizes, key=lambda n: mean[n])
    if gif:
        run = run_terminal(opts, best, 0, keep_tracks=True)
        animate_terminal(layout.grid, run.tracks, out / "terminal.gif", best, start=600)
        written.append("terminal.gif")
    summary: dict[str, Any] = {
        "hours": hours, "seeds": seeds, "cranes": cranes, "crane_ceiling": round(ceiling, 2),
        "best_agvs": best,
        "by_agvs": {str(n): {
            "moves_per_qc_hour": round(mean[n], 2),
            "utilisation": round(sum(r.utilisation for r in rows if r.agvs == n) / seeds, 3),
            "waiting_s_per_move": round(sum(r.waiting_s_per_move for r in rows if r.agvs == n) / seeds, 1),
            "delay_cost": round(sum(r.delay_cost for r in rows if r.agvs == n) / seeds, 1),
            "collisions": sum(r.collisions for r in rows if r.agvs == n),
            "deadlocks": sum(r.deadlocks for r in rows if r.agvs == n)} for n in sizes},
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    written.append("summary.json")
    for n in sizes:
        d = summary["by_agvs"][str(n)]
        typer.echo(f"{n} AGVs: {d['moves_per_qc_hour']} moves/QC/h, utilisation {d['utilisation']}, "
                   f"waiting {d['waiting_s_per_move']} s/move, crane idle {d['delay_cost']} s/QC/h, "
                   f"collisions {d['collisions']}, deadlocks {d['deadlocks']}")
    typer.echo(f"wrote {', '.join(str(out / w) for w in written)}")


def register(app: typer.Typer) -> None:
    """Add ``lifelong`` to the ``agvplan`` app."""
    from agvplan.cli.core import OneLineErrorCommand

    app.command("lifelong", cls=OneLineErrorCommand, no_args_is_help=True)(lifelong_command)
