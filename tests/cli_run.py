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
