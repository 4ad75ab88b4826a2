"""VDA 5050 commands: ``agvplan vda5050 export | validate | run | vehicles`` (issue 14).

Exit codes: 0 success (every message valid; every mission done), 1 violations found / a
mission not done (listed) / timeout, 2 bad input (one line, e.g. a broker that is not there).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]

vda = typer.Typer(help="VDA 5050 2.1 orders over MQTT: export, validate, run a fleet, simulate vehicles.",
                  no_args_is_help=True)


def _opts(manufacturer: str | None, cell_size: float | None, speed: float | None):
    from agvplan.vda5050.config import Vda5050Options

    given = {"manufacturer": manufacturer, "cell_size": cell_size, "speed": speed}
    return Vda5050Options(**{k: v for k, v in given.items() if v is not None})


def export_command(
    schedule: Annotated[Path, typer.Argument(help="schedule JSON of agvplan fleet (grid or roadmap)")],
    out: Annotated[Path, typer.Option("--out", help="folder for the order files")],
    manufacturer: Annotated[str | None, typer.Option(help="VDA 5050 manufacturer")] = None,
    cell_size: Annotated[float | None, typer.Option(help="metres per grid cell")] = None,
    speed: Annotated[float | None, typer.Option(help="vehicle speed m/s")] = None,
) -> None:
    """Write the VDA 5050 orders of a schedule (one order per mission, updates as it runs)."""
    from agvplan.vda5050.export import export_schedule

    n = export_schedule(schedule, out, _opts(manufacturer, cell_size, speed))
    typer.echo(f"wrote {n} order messages below {out}")


def validate_command(
    target: Annotated[Path, typer.Argument(help="a message file (.json / .jsonl) or a folder")],
) -> None:
    """Check messages against the VDA 5050 2.1.0 schemas and the semantic rules."""
    from agvplan.vda5050.validate import read_messages, validate_records

    v = validate_records(read_messages(target))
    for line in v.violations[:50]:
        typer.echo(line)
    typer.echo(f"{v.count} messages, {len(v.violations)} violations")
    if v.violations:
        raise typer.Exit(1)


def run_command(
    target: Annotated[Path, typer.Argument(help="fleet YAML, LIF file or openTCS plant model")],
    broker: Annotated[str, typer.Option("--broker", help="mqtt://HOST:PORT")],
    sim_vehicles: Annotated[bool, typer.Option("--sim-vehicles", help="start simulated vehicles in-process")] = False,
    timeout: Annotated[float, typer.Option("--timeout", help="seconds before giving up")] = 120.0,
    out: Annotated[Path | None, typer.Option("--out", help="folder for plan.json and messages.jsonl")] = None,
    vehicles: Annotated[int, typer.Option("--vehicles", help="vehicles on a LIF / openTCS map")] = 4,
    seed: Annotated[int, typer.Option("--seed", help="seed of missions and simulated delays")] = 0,
    time_scale: Annotated[float, typer.Option("--time-scale", help="simulated seconds per real second")] = 1.0,
) -> None:
    """Plan, publish orders, follow the vehicles' states and release base until all are done."""
    from agvplan.vda5050.master import run_master

    code = run_master(target, broker, sim_vehicles=sim_vehicles, timeout=timeout, out=out,
                      vehicles=vehicles, seed=seed, time_scale=time_scale, echo=typer.echo)
    raise typer.Exit(code)


def vehicles_command(
    target: Annotated[Path, typer.Argument(help="fleet YAML, LIF file or openTCS plant model")],
    broker: Annotated[str, typer.Option("--broker", help="mqtt://HOST:PORT")],
    vehicles: Annotated[int, typer.Option("--vehicles", help="vehicles on a LIF / openTCS map")] = 4,
    seed: Annotated[int, typer.Option("--seed", help="seed of the simulated delays")] = 0,
    time_scale: Annotated[float, typer.Option("--time-scale", help="simulated seconds per real second")] = 1.0,
    timeout: Annotated[float, typer.Option("--timeout", help="seconds to run")] = 600.0,
) -> None:
    """Run simulated VDA 5050 vehicles at the fleet's starts until the timeout."""
    from agvplan.vda5050.master import run_vehicles

    run_vehicles(target, broker, vehicles=vehicles, seed=seed, time_scale=time_scale, timeout=timeout)


def register(app: typer.Typer) -> None:
    """Add the ``vda5050`` group to the ``agvplan`` app."""
    from agvplan.cli.core import OneLineErrorCommand

    vda.command("export", cls=OneLineErrorCommand, no_args_is_help=True)(export_command)
    vda.command("validate", cls=OneLineErrorCommand, no_args_is_help=True)(validate_command)
    vda.command("run", cls=OneLineErrorCommand, no_args_is_help=True)(run_command)
    vda.command("vehicles", cls=OneLineErrorCommand, no_args_is_help=True)(vehicles_command)
    app.add_typer(vda, name="vda5050")
