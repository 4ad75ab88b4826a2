"""``agvplan paper``: the paper's section 6 in one command (issue 3 points 1, 3 and 4).

Thin: builds a :class:`~agvplan.experiments.paper.PaperConfig`, runs
:func:`~agvplan.experiments.paper.run_paper` with a rich progress bar on stderr, draws the
figures with :mod:`agvplan.viz.paper` and writes ``report.md``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from rich.progress import Progress

__all__ = ["paper_command", "register"]


class _RichProgress:
    """Adapter of :class:`rich.progress.Progress` to the experiments' progress protocol."""

    def __init__(self, progress: Progress) -> None:
        self._p = progress

    def task(self, label: str, total: int):  # noqa: ANN201 - a plain callable
        tid = self._p.add_task(label, total=total)
        return lambda: self._p.advance(tid)


def paper_command(
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("agvplan-paper"),
    runs: Annotated[int | None, typer.Option(
        "--runs", help="seeded runs per (map, algorithm), seeds 0..R-1 (default 20; 3 with --quick)",
    )] = None,
    maps: Annotated[str | None, typer.Option(
        "--maps", help="comma-separated built-in maps (default all six; --quick: classic,"
        "concave_trap)")] = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="3 runs on classic and concave_trap, ablation 3 runs on classic")] = False,
    scale: Annotated[bool, typer.Option(
        "--scale", help="also run the colonies on larger MovingAI maps (report section 'Larger maps')")] = False,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="worker processes (default min(2, cores)); results do not depend on it")] = None,
    no_ablation: Annotated[bool, typer.Option(
        "--no-ablation", help="skip the ablation runs")] = False,
    scale_time_limit: Annotated[float, typer.Option(
        "--scale-time-limit", help="seconds per run in --scale")] = 2.0,
) -> None:
    """Run the paper's experiments (100 ants, 150 iterations, Q = 1, Theta = 10) and write CSVs,
    report.md and figures."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    from agvplan.errors import InputError
    from agvplan.experiments import paper as xp

    if workers is None:
        workers = max(1, min(2, os.cpu_count() or 1))
    if runs is not None and runs < 1:
        raise InputError(f"--runs must be a positive integer, got {runs!r}")
    if workers < 1:
        raise InputError(f"--workers must be a positive integer, got {workers!r}")
    if not scale_time_limit > 0:
        raise InputError(f"--scale-time-limit must be positive, got {scale_time_limit!r}")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".agvplan-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"--out {str(out)!r}: cannot write there ({exc.strerror})") from None
    config = xp.PaperConfig.make(out=out, runs=runs, maps=maps, quick=quick, scale=scale,
                                 workers=workers, ablation=not no_ablation,
                                 scale_time_limit=scale_time_limit)
    err = Console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=err) as bar:
        res = xp.run_paper(config, _RichProgress(bar))
    from agvplan.viz.paper import paper_figures

    notes = paper_figures(res, config.out)
    scale_lines: list[str] = []
    if res.scale is not None:
        from agvplan.experiments.scale import scale_report_lines

        scale_lines = scale_report_lines(res.scale)
    elif res.scale_note:
        err.print(f"agvplan: {res.scale_note}")
    report = xp.write_report(res, notes, scale_lines)
    err.print(f"agvplan paper: wrote {report.parent}/ (results.csv, summary.csv, report.md, "
              f"figures) in {res.wall_s:.1f} s")


def register(app: typer.Typer) -> None:
    """Add the ``paper`` command."""
    app.command("paper")(paper_command)
