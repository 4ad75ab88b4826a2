"""The ``agvplan`` command line (typer). Thin: every command calls the public API.

Each command group lives in its own module with a ``register(app)`` function; :func:`main`
turns every :class:`~agvplan.errors.InputError` and usage error into one line on stderr with
exit code 2.
"""

from __future__ import annotations

import os
import sys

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

_MODULES = ("core", "demo", "paper", "dynamic", "fleet", "bench")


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


def fail(message: str, code: int = 2) -> None:
    """Print ``agvplan: error: message`` on stderr and exit with ``code``."""
    print(f"agvplan: error: {message}", file=sys.stderr)
    raise SystemExit(code)


def interrupted(fast_exit: bool = False) -> None:
    """Print ``agvplan: interrupted`` on stderr and exit with 130 (the code of SIGINT).

    With ``fast_exit`` the process ends at once after flushing its output: the interpreter's
    shutdown takes seconds once numba is loaded, and Ctrl-C should stop within one. Every file
    agvplan writes is complete by then (atomic writes have unwound, scen rows are on disk)."""
    print("agvplan: interrupted", file=sys.stderr)
    if fast_exit:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(130)
    raise SystemExit(130)


def main(argv: list[str] | None = None) -> None:
    """Console entry point. ``argv`` None: the process's own arguments (the ``agvplan``
    command); then Ctrl-C ends the process at once (see :func:`interrupted`)."""
    try:
        rv = app(args=argv, prog_name="agvplan", standalone_mode=False)
    except InputError as exc:
        fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    except KeyboardInterrupt:
        interrupted(fast_exit=argv is None)
    except Exception as exc:
        kinds = _kinds(exc)
        if "NoArgsIsHelpError" in kinds:  # typer has printed the help already
            raise SystemExit(0) from None
        if kinds & {"UsageError", "ClickException"}:
            fail(exc.format_message().replace("\n", " "))  # type: ignore[attr-defined]
        if "Abort" in kinds:  # click's wrapping of a KeyboardInterrupt
            interrupted(fast_exit=argv is None)
        if "Exit" in kinds:
            raise SystemExit(getattr(exc, "exit_code", 0)) from None
        raise
    if rv == 130:  # typer turns KeyboardInterrupt into a silent 130
        interrupted(fast_exit=argv is None)
    raise SystemExit(rv if isinstance(rv, int) else 0)
