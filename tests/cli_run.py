"""Running the CLI in-process from a test (one helper for every test file)."""

from __future__ import annotations

from agvplan.cli import main


def run_cli(argv, capsys) -> tuple[int, str, str]:
    """Run ``agvplan argv`` in-process; return (exit code, stdout, stderr)."""
    capsys.readouterr()
    try:
        main([str(a) for a in argv])
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    out, err = capsys.readouterr()
    return code, out, err


def command_tree() -> dict[tuple[str, ...], object]:
    """Every command and group of the ``agvplan`` app (click objects) by its path; ``()`` is
    the app itself."""
    import typer

    from agvplan.cli import app

    found: dict[tuple[str, ...], object] = {}

    def walk(cmd, prefix: tuple[str, ...]) -> None:  # duck-typed: typer may vendor its own click
        found[prefix] = cmd
        if isinstance(getattr(cmd, "commands", None), dict):
            for name, sub in cmd.commands.items():
                walk(sub, (*prefix, name))

    walk(typer.main.get_command(app), ())
    return found
