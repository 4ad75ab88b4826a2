"""The ``agvplan`` command line (typer). Thin: every command calls the public API.

Each command group lives in its own module with a ``register(app)`` function; :func:`main`
turns every :class:`~agvplan.errors.InputError` and usage error into one line on stderr with
exit code 2.
"""

from __future__ import annotations

import sys

import click
import typer

from agvplan.errors import InputError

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


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    try:
        rv = app(args=argv, prog_name="agvplan", standalone_mode=False)
    except InputError as exc:
        fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    except click.exceptions.UsageError as exc:
        fail(exc.format_message().replace("\n", " "))
    except click.exceptions.ClickException as exc:
        fail(exc.format_message().replace("\n", " "))
    except (click.exceptions.Abort, KeyboardInterrupt):
        print("agvplan: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    except click.exceptions.Exit as exc:
        raise SystemExit(exc.exit_code) from None
    raise SystemExit(rv if isinstance(rv, int) else 0)
