"""The ``agvplan`` command line (typer). Thin: every command calls the public API.

Each command group lives in its own module with a ``register(app)`` function; :func:`main`
turns every :class:`~agvplan.errors.InputError` and usage error into one line on stderr with
exit code 2.
"""

from __future__ import annotations

import inspect
import sys
from typing import Annotated

import typer

from agvplan.errors import InputError


def _kinds(exc: BaseException) -> set[str]:
    """Class names in the MRO of ``exc``: click and typer's bundled click share these names."""
    return {cls.__name__ for cls in type(exc).__mro__}


app = typer.Typer(
    name="agvplan",
    help="AGV path planning on grid maps: ant colonies (TACA, IACA, IACA-ADPA), A*, "
    "scroll-window local planning, multi-AGV time windows.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)



def _version_text() -> str:
    """``agvplan X.Y.Z`` from the installed package metadata (the source's version otherwise)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"agvplan {version('agvplan')}"
    except PackageNotFoundError:  # running from a source tree that was never installed
        from agvplan import __version__

        return f"agvplan {__version__}"


def _print_version(value: bool) -> None:
    if value:
        typer.echo(_version_text())
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_print_version, is_eager=True,
                     help="Print the agvplan version and exit."),
    ] = False,
) -> None:
    """AGV path planning on grid maps: ant colonies (TACA, IACA, IACA-ADPA), A*, scroll-window
    local planning, multi-AGV time windows."""


_MODULES = ("core", "demo", "paper", "dynamic", "fleet", "bench", "lifelong", "vda5050")


def _register_all() -> None:
    import importlib

    for name in _MODULES:
        try:
            module = importlib.import_module(f"agvplan.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"agvplan.cli.{name}":
                continue  # command group not built yet
            raise
        module.register(app)


_register_all()


def _reflow(text: str) -> str:
    """Join the lines of each help paragraph, so the terminal wraps it at its own width (typer
    keeps a docstring's line breaks). Paragraphs with list or indented lines stay as written."""
    paragraphs = inspect.cleandoc(text).split("\n\n")
    keep = ("-", "*", "|", " ", "\b")
    return "\n\n".join(
        p if any(line.startswith(keep) for line in p.splitlines()) else " ".join(p.split("\n"))
        for p in paragraphs
    )


def _reflow_help(group: typer.Typer) -> None:
    """Apply :func:`_reflow` to the help of every command and sub-group of ``group``."""
    for info in group.registered_commands:
        doc = info.help or inspect.getdoc(info.callback)
        if doc:
            info.help = _reflow(doc)
    for ginfo in group.registered_groups:
        if ginfo.typer_instance is not None:
            _reflow_help(ginfo.typer_instance)


_reflow_help(app)


def fail(message: str, code: int = 2) -> None:
    """Print ``agvplan: error: message`` on stderr and exit with ``code``."""
    print(f"agvplan: error: {message}", file=sys.stderr)
    raise SystemExit(code)


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    try:
        rv = app(args=argv, prog_name="agvplan", standalone_mode=False)
    except InputError as exc:
        fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    except KeyboardInterrupt:
        print("agvplan: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception as exc:
        kinds = _kinds(exc)
        if "NoArgsIsHelpError" in kinds:  # typer has printed the help already
            raise SystemExit(0) from None
        if kinds & {"UsageError", "ClickException"}:
            fail(exc.format_message().replace("\n", " "))  # type: ignore[attr-defined]
        if "Abort" in kinds:
            print("agvplan: interrupted", file=sys.stderr)
            raise SystemExit(130) from None
        if "Exit" in kinds:
            raise SystemExit(getattr(exc, "exit_code", 0)) from None
        raise
    if rv == 130:  # typer turns KeyboardInterrupt into a silent 130
        print("agvplan: interrupted", file=sys.stderr)
    raise SystemExit(rv if isinstance(rv, int) else 0)
