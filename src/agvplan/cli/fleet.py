"""Fleet commands: ``agvplan fleet`` and ``agvplan terminal``.

Exit codes of ``fleet``: 0 every AGV has a conflict-free schedule (and, with ``--execute``, the
run finished without collision and every AGV arrived), 1 otherwise (failures are listed), 2 bad
input. ``--execute`` (``--local window``, the default) lets every AGV avoid the
others with its scroll window and PSO (collision-free by construction; in very dense fleets an AGV
can end stuck, and is then listed); ``--local order`` keeps the schedule's order of cell visits
(never stuck on a conflict-free schedule, least delay).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from agvplan.errors import InputError

__all__ = ["register"]

_METHODS = "auto|itw|sipp|independent|pibt|lacam"


def _instance(target: str, scen: str | None, agents: int | None, connectivity: int | None):
    from agvplan.fleet import load_fleet_yaml, load_scen_instance

    p = Path(target)
    if p.suffix.lower() in (".yaml", ".yml"):
        if scen is not None or agents is not None:
            raise InputError("--scen/--agents go with a MAP, not with a fleet YAML")
        return load_fleet_yaml(p, connectivity=connectivity)
    if scen is None:
        raise InputError(f"{target}: give a fleet YAML, or a MAP with --scen FILE --agents N")
    if agents is None:
        raise InputError("--scen needs --agents N (the first N rows are used)")
    if not p.exists():
        raise InputError(f"map file not found: {target}")
    return load_scen_instance(p, scen, agents, connectivity=connectivity or 4)


def _check_out(path: Path | None, suffix: str, option: str) -> None:
    if path is None:
        return
    if suffix and path.suffix.lower() != suffix:
        raise InputError(f"{option} must end in {suffix}: {path}")
    if not path.parent.exists():
        raise InputError(f"{option}: folder {path.parent} does not exist")


def _summary(d: dict, title: str) -> None:
    m = d["metrics"]
    lb = m["sum_of_costs_lower_bound"]
    ratio = f" ({m['sum_of_costs'] / lb:.3f} x lb)" if lb and m["solved"] else ""
    typer.echo(
        f"{title}: {m['n_solved']}/{m['n_agents']} AGVs scheduled, solved={m['solved']}, "
        f"makespan {m['makespan']}, sum of costs {m['sum_of_costs']}{ratio}, "
        f"lower bound {lb}, total wait {m['total_wait']}, "
        f"planning {m['planning_time_s']:.3f} s"
    )
    cr = m["conflicts_resolved"]
    typer.echo(
        "conflicts resolved: node {node}, swap {swap}, crossing {crossing} "
        "(by wait {by_wait}, by re-route {by_reroute})".format(**cr)
    )
    if "conflicts" in m:
        c = m["conflicts"]
        typer.echo(f"conflicts found: node {c['node']}, swap {c['swap']}, crossing {c['crossing']}")
    if m.get("method_used") and m.get("first_solution_s") is not None:
        typer.echo(f"first plan by {m['method_used']} in {m['first_solution_s']:.3f} s, "
                   f"{len(m['refinement']) - 1} improvements")
    if m.get("status") == "interrupted":
        typer.echo("interrupted: the best plan found so far is kept")
    if m.get("status") == "no_solution":
        typer.echo("no solution: no conflict-free plan exists (the search space is exhausted)")
    failed = [str(a["id"]) for a in d["agents"] if not a["path"]]
    if failed:
        typer.echo(f"failed AGVs ({len(failed)}): {', '.join(failed[:20])}")
    ex = m.get("execution")
    if ex:
        typer.echo(
            f"execution: {ex.get('local', 'order')} mode, "
            f"{ex['completed']}/{ex['n_agents']} arrived, collisions {ex['collisions']}, "
            f"makespan {ex['makespan']} (planned {ex['planned_makespan']}), delay cost "
            f"{ex['delay_cost']} steps, "
            f"{ex['injected_delays']} injected delays"
        )
        if "events" in ex:
            typer.echo("window events: " + ", ".join(f"{k} {v}" for k, v in ex["events"].items()))
        if ex.get("unfinished"):
            typer.echo(f"not arrived (deadlock or step limit): "
                       f"{', '.join(str(i) for i in ex['unfinished'][:20])}")


_SECTIONS = ("fleet", "execution", "window", "pso")


def _fleet_options(set_: list[str] | None, given: dict) -> tuple[dict, dict, dict]:
    """Split ``--set`` into fleet options (``fleet.NAME=VALUE``), execution sections
    (``execution.*``, ``window.*``, ``pso.*``) and planner parameters (``NAME=VALUE``); explicit
    flags (``given``, None when not given) win over ``--set``."""
    from agvplan.cli.core import parse_set
    from agvplan.options import parse_assignments

    dotted = [s for s in set_ or [] if "." in s.partition("=")[0]]
    plain = [s for s in set_ or [] if "." not in s.partition("=")[0]]
    sections = parse_assignments(dotted)
    unknown = sorted(set(sections) - set(_SECTIONS))
    if unknown:
        raise InputError(f"unknown option section {unknown[0]!r} (sections: "
                         f"{', '.join(_SECTIONS)}; see agvplan algos)")
    opts = dict(sections.pop("fleet", {}))
    opts.update({k: v for k, v in given.items() if v is not None})
    return opts, sections, parse_set(plain)


class _ProgressBar:
    """A progress bar on stderr for runs longer than a second, when stderr is a terminal."""

    def __init__(self) -> None:
        import sys

        self.enabled = sys.stderr.isatty()
        self.bar: Any = None
        self.task: Any = None

    def __call__(self, elapsed: float, limit: float, soc: int | None) -> None:
        if not self.enabled or elapsed < 1.0:
            return
        if self.bar is None:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("fleet"), BarColumn(), TimeElapsedColumn(),
                                TextColumn("{task.description}"),
                                console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("", total=limit)
        desc = "" if soc is None else f"sum of costs {soc}"
        self.bar.update(self.task, completed=min(elapsed, limit), description=desc)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _roadmap_fleet(target: str, json_out: Path | None, scen: str | None,
                   agents: int | None, seed: int | None) -> bool:
    """Plan on a roadmap (a LIF or openTCS file, or a fleet YAML whose map is one) and report;
    False when ``target`` is a grid map or a grid fleet YAML."""
    from agvplan.vda5050.config import plan_fleet_file, uses_roadmap

    if not uses_roadmap(target):
        return False
    if scen is not None or agents is not None:
        raise InputError("--scen/--agents go with a grid MAP, not with a roadmap")
    result = plan_fleet_file(target, seed=seed or 0)
    d = result.to_dict()
    if json_out is not None:
        result.write_json(json_out)
    _summary(d, f"{d['method']} on {d['map']} (roadmap, tick {d['tick']} s)")
    if json_out is not None:
        typer.echo(f"wrote {json_out}")
    if not result.solved:
        raise typer.Exit(1)
    return True


def fleet_command(
    target: Annotated[str, typer.Argument(help="a fleet YAML, a LIF or openTCS roadmap, or a "
                                          "MAP used with --scen")],
    scen: Annotated[str | None, typer.Option("--scen", help="MovingAI MAPF .scen file")] = None,
    agents: Annotated[int | None, typer.Option("--agents", help="first N scen rows")] = None,
    method: Annotated[str | None, typer.Option(help=_METHODS + " (default auto)")] = None,
    time_limit: Annotated[
        float | None, typer.Option("--time-limit", help="seconds for the plan (default 2); "
                                   "auto refines until then")
    ] = None,
    planner: Annotated[
        str | None, typer.Option(help="spatial planner of itw (default iaca-adpa+)")
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="fleet.NAME=VALUE (fleet option) or "
                                       "NAME=VALUE (planner parameter); repeat")
    ] = None,
    reroute: Annotated[str | None, typer.Option(help="ITW re-route step: detour|sipp")] = None,
    margin: Annotated[
        int | None, typer.Option(help="safety margin in steps (>= 1 forbids following)")
    ] = None,
    order: Annotated[
        str | None, typer.Option(help="priority: release|longest|shortest|given")
    ] = None,
    restarts: Annotated[int | None, typer.Option(help="extra passes with random priorities")] = None,
    reserve_starts: Annotated[
        bool | None, typer.Option(help="treat the start cells of AGVs not yet planned as walls (prioritized planning)")
    ] = None,
    connectivity: Annotated[
        int | None, typer.Option(help="4 or 8 (default: 4 for scens, the YAML's value)")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="seed of the run")] = None,
    json_out: Annotated[Path | None, typer.Option(
        "--json", metavar="FILE", help="write the schedule to FILE (.json)")] = None,
    gif: Annotated[Path | None, typer.Option(
        "--gif", metavar="FILE", help="write the schedule step by step to FILE (.gif), as "
        "executed with --execute")] = None,
    execute: Annotated[bool, typer.Option("--execute", help="run the schedule")] = False,
    delay_prob: Annotated[float, typer.Option(help="random delay probability (--execute)")] = 0.0,
    local: Annotated[
        str | None, typer.Option("--local", help="execution: window (default: every AGV avoids "
                                 "the others with its scroll window + PSO) | order (keep the "
                                 "planned order of cell visits: least delay, never stuck)")
    ] = None,
) -> None:
    """Plan many AGVs on one map (default auto: a complete plan, then refined) and write it."""
    from agvplan.fleet import plan_fleet
    from agvplan.fleet.execute import execute_schedule

    if connectivity is not None and connectivity not in (4, 8):
        raise InputError(f"--connectivity must be 4 or 8, got {connectivity}")
    if not 0.0 <= delay_prob < 1.0:
        raise InputError(f"--delay-prob must be in [0, 1), got {delay_prob}")
    if not execute and (delay_prob != 0.0 or local is not None):
        raise InputError("--delay-prob and --local only apply with --execute")
    local_flag, local = local, local or "window"
    if local not in ("order", "window"):
        raise InputError(f"--local must be 'window' or 'order', got {local!r}")
    _check_out(json_out, ".json", "--json")
    _check_out(gif, ".gif", "--gif")
    opts, sections, params = _fleet_options(set_, {
        "method": method, "time_limit": time_limit, "planner": planner, "reroute": reroute,
        "margin": margin, "order": order, "restarts": restarts,
        "reserve_starts": reserve_starts, "seed": seed})
    if sections and not execute:
        raise InputError(f"--set {sorted(sections)[0]}.* only applies with --execute")
    if _roadmap_fleet(target, json_out, scen, agents, seed):
        return
    inst = _instance(target, scen, agents, connectivity)
    bar = _ProgressBar()
    try:
        result = plan_fleet(inst, planner_params=params, progress=bar, **opts)
    finally:
        bar.close()
    ok = result.solved
    execution = None
    if execute:
        from agvplan.fleet.execute import execution_config

        cfg = execution_config(sections, {"delay_prob": delay_prob, "margin": margin or 0})
        if local_flag is not None or "local" not in sections.get("execution", {}):
            cfg = cfg.model_copy(update={"local": local})  # an explicit --local wins over --set
        execution = execute_schedule(result, cfg, seed=seed or 0)
        result.extra["execution"] = execution.metrics
        ok = ok and execution.metrics["collisions"] == 0 and not execution.metrics["deadlock"]
    if json_out is not None:
        result.write_json(json_out)
    d = result.to_dict()
    _summary(d, f"{result.method} on {inst.grid.name} ({inst.grid.connectivity}-connected)")
    if gif is not None:
        from agvplan.viz.fleet import animate_fleet

        if execution is not None:
            paths, ids = execution.paths, [a.spec.id for a in result.agents if a.solved]
        else:
            paths, ids = result.paths(), [a.spec.id for a in result.agents]
        what = "as executed" if execution is not None else "as planned"
        animate_fleet(inst.grid, paths, gif, ids=ids,
                      title=f"{result.method} schedule of {len(ids)} AGVs, {what}")
        typer.echo(f"wrote {gif}")
    if json_out is not None:
        typer.echo(f"wrote {json_out}")
    if not ok:
        raise typer.Exit(1)


def terminal_command(
    cranes: Annotated[int | None, typer.Option("--cranes", help="Q quay cranes [2; 4 with --lifelong]")] = None,
    blocks: Annotated[int | None, typer.Option("--blocks", help="B yard blocks [4; 8 with --lifelong]")] = None,
    agvs: Annotated[str, typer.Option("--agvs", help="N AGVs (--lifelong: N1,N2,...)")] = "6",
    tasks: Annotated[int, typer.Option("--tasks", help="T container moves")] = 12,
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("terminal"),
    method: Annotated[str, typer.Option(help=_METHODS)] = "auto",
    planner: Annotated[str, typer.Option(help="spatial planner of itw")] = "iaca-adpa+",
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="planner parameter NAME=VALUE (repeat)")
    ] = None,
    connectivity: Annotated[int, typer.Option(help="4 or 8")] = 8,
    seed: Annotated[int, typer.Option(help="seed of the task generator and planner")] = 0,
    gif: Annotated[bool, typer.Option(
        "--gif/--no-gif", help="also write OUT/schedule.gif, the schedule step by step "
        "(--lifelong: OUT/terminal.gif, the best fleet size's run)")] = False,
    lifelong: Annotated[bool, typer.Option("--lifelong", help="run the terminal for --hours")] = False,
    hours: Annotated[float, typer.Option("--hours", help="--lifelong: simulated hours")] = 1.0,
    seeds: Annotated[int, typer.Option("--seeds", help="--lifelong: seeds per fleet size")] = 20,
) -> None:
    """Generate a container terminal (map, fleet YAML), plan it and draw it."""
    if lifelong:
        from agvplan.cli.lifelong import terminal_lifelong

        return terminal_lifelong(hours, agvs, out, seeds, 4 if cranes is None else cranes,
                                 8 if blocks is None else blocks, gif)
    cranes = 2 if cranes is None else cranes
    blocks = 4 if blocks is None else blocks
    try:
        n_agvs = int(agvs)
    except ValueError:
        raise InputError(f"--agvs expects a number of AGVs, got {agvs!r}") from None
    import numpy as np

    from agvplan.cli.core import parse_set
    from agvplan.fleet import plan_fleet
    from agvplan.fleet.instance import dump_fleet_yaml
    from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance
    from agvplan.io.movingai import write_movingai_map
    from agvplan.viz.fleet import animate_fleet, plot_terminal

    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    layout = make_terminal(cranes, blocks, connectivity=connectivity)
    inst = terminal_instance(layout, n_agvs, make_tasks(layout, tasks, np.random.default_rng(seed)))
    # plan first, so that a bad method or planner writes nothing
    result = plan_fleet(inst, method, planner=planner, planner_params=parse_set(set_), seed=seed)
    out.mkdir(parents=True, exist_ok=True)
    inst.map_path = "terminal.map"
    write_movingai_map(layout.grid, out / "terminal.map")
    dump_fleet_yaml(inst, out / "fleet.yaml", "terminal.map")
    result.write_json(out / "schedule.json")
    plot_terminal(layout, out / "terminal.png", result.paths())
    written = ["terminal.map", "fleet.yaml", "schedule.json", "terminal.png"]
    if gif:
        animate_fleet(layout.grid, result.paths(), out / "schedule.gif",
                      ids=[str(a.spec.id).removeprefix("agv") for a in result.agents], title=method)
        written.append("schedule.gif")
    _summary(result.to_dict(), f"terminal {layout.grid.width}x{layout.grid.height}, {method}")
    typer.echo(f"wrote {', '.join(str(out / w) for w in written)}")
    if not result.solved:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``fleet`` and ``terminal`` to the ``agvplan`` app."""
    from agvplan.cli.core import OneLineErrorCommand

    app.command("fleet", cls=OneLineErrorCommand, no_args_is_help=True)(fleet_command)
    app.command("terminal", cls=OneLineErrorCommand)(terminal_command)

