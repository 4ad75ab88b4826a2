"""``agvplan bench SPEC --out DIR``, ``agvplan bench export DIR --csv|--parquet``, ``agvplan report DIR``.

``bench`` is a group that runs a sweep when its first argument is a spec file and dispatches to
the ``export`` subcommand when the first argument is ``export``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click
import typer
from typer.core import TyperGroup

from agvplan.errors import InputError

if TYPE_CHECKING:  # the click that typer vendors: its groups get its contexts
    from typer._click import Context

__all__ = ["register"]


try:  # typer >= 0.2x vendors click; its usage errors are not click's
    from typer._click.exceptions import UsageError as _TyperUsageError
except ImportError:  # pragma: no cover - older typer uses click itself
    _TyperUsageError = click.UsageError  # type: ignore[misc, assignment]


def _as_click(exc: Exception) -> click.UsageError:
    msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    return click.UsageError(msg)


class _BenchGroup(TyperGroup):
    """A group whose callback takes a SPEC argument unless a subcommand name comes first.

    Usage errors are re-raised as :class:`click.UsageError` so that ``agvplan.cli.main`` prints
    them as one line with exit code 2.
    """

    def collect_usage_pieces(self, ctx: Context) -> list[str]:
        return ["SPEC --out DIR [OPTIONS]  |  export DIR --csv|--parquet"]

    def invoke(self, ctx: Context) -> object:
        try:
            return super().invoke(ctx)
        except _TyperUsageError as exc:
            raise _as_click(exc) from None

    def parse_args(self, ctx: Context, args: list[str]) -> list[str]:
        try:
            return self._parse(ctx, args)
        except _TyperUsageError as exc:
            if type(exc).__name__ == "NoArgsIsHelpError":
                raise
            raise _as_click(exc) from None

    def _parse(self, ctx: Context, args: list[str]) -> list[str]:
        if args and args[0] in self.commands:
            saved = self.params
            self.params = [p for p in saved if p.name != "spec"]
            try:
                rest = super().parse_args(ctx, args)
            finally:
                self.params = saved
            ctx.params.setdefault("spec", None)
            return rest
        ctx.allow_interspersed_args = True  # options may follow SPEC
        rest = super().parse_args(ctx, args)
        protected = list(getattr(ctx, "_protected_args", None) or [])
        if rest or protected:
            extra = " ".join([*protected, *rest])
            # typer's vendored context: click's UsageError only keeps it for the usage line
            raise click.UsageError(f"unexpected extra arguments: {extra}", ctx)  # type: ignore[arg-type]
        return rest


bench_app = typer.Typer(
    cls=_BenchGroup,
    invoke_without_command=True,
    no_args_is_help=True,
    add_completion=False,
    help="Run a benchmark sweep (SPEC.yaml --out DIR), or export its results (export DIR).",
)


@bench_app.callback(invoke_without_command=True)
def bench(
    ctx: typer.Context,
    spec: Path = typer.Argument(
        None, metavar="SPEC", help="Experiment spec (YAML), see benchmarks/specs/."
    ),
    out: Path = typer.Option(None, "--out", "-o", help="Output directory (results.sqlite)."),
    workers: int = typer.Option(
        None, "--workers", "-w", help="Local worker processes (default: all cores; 0 = no Dask)."
    ),
    scheduler: str = typer.Option(
        None, "--scheduler", help="Address of an existing Dask scheduler, tcp://host:port."
    ),
    batch_size: int = typer.Option(None, "--batch-size", help="Runs per Dask task."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Run every run of SPEC not yet in DIR (resumes an interrupted sweep)."""
    if ctx.invoked_subcommand is not None:
        return
    if spec is None:
        raise click.UsageError("missing argument SPEC (a YAML experiment spec)")
    if out is None:
        raise click.UsageError("missing option --out DIR")
    if workers is not None and scheduler is not None:
        raise click.UsageError("give --workers or --scheduler, not both")
    if batch_size is not None and batch_size < 1:
        raise InputError(f"--batch-size must be >= 1, got {batch_size}")
    if workers is not None and workers < 0:
        raise InputError(f"--workers must be >= 0, got {workers}")
    from agvplan.bench.runner import run_experiment
    from agvplan.bench.spec import load_spec

    exp = load_spec(spec)
    try:
        summary = run_experiment(
            exp,
            out,
            workers=workers,
            scheduler=scheduler,
            batch_size=batch_size,
            progress=not quiet and sys.stderr.isatty(),
        )
    except KeyboardInterrupt:
        print(
            "agvplan: interrupted; finished runs are stored, rerun the same command to resume",
            file=sys.stderr,
        )
        raise typer.Exit(130) from None
    print(
        f"{exp.name}: {summary.done} runs done, {summary.skipped} stored rows reused, "
        f"{summary.errors} errors, {summary.elapsed_s:.1f} s, {summary.workers} workers -> "
        f"{Path(out) / 'results.sqlite'}"
        + (
            " (" + ", ".join(f"{k} {v:.1f} s" for k, v in summary.phases.items()) + ")"
            if summary.phases
            else ""
        )
    )
    if summary.errors:
        raise typer.Exit(1)


@bench_app.command("export")
def export(
    directory: Path = typer.Argument(..., metavar="DIR", help="A bench output directory."),
    csv: bool = typer.Option(False, "--csv", help="Write DIR/results.csv."),
    parquet: bool = typer.Option(False, "--parquet", help="Write DIR/results.parquet (pyarrow)."),
    mix_versions: bool = typer.Option(
        False, "--mix-versions",
        help="Export rows of one algorithm from different code versions together."),
) -> None:
    """Write one row per run (key + the plan JSON's scalar keys) as CSV or Parquet."""
    from agvplan.bench.store import MixedVersionsError, export_results

    if csv == parquet:
        raise click.UsageError("give exactly one of --csv or --parquet")
    try:
        path = export_results(directory, "csv" if csv else "parquet", mix_versions=mix_versions)
    except MixedVersionsError as exc:
        raise InputError(f"{exc} (pass --mix-versions to export them together)") from None
    print(path)


def report(
    directory: Path = typer.Argument(..., metavar="DIR", help="A bench output directory."),
) -> None:
    """Write DIR/report.md and PNG plots (gap, success rate, run time vs size, convergence)."""
    from agvplan.viz.report import write_report

    path = write_report(directory)
    print(path)


def register(app: typer.Typer) -> None:
    """Add ``bench`` (with ``export``) and ``report`` to the main app."""
    app.add_typer(bench_app, name="bench")
    app.command("report")(report)

