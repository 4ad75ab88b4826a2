"""User-facing text names only what users have: no issue numbers, no SPEC sections, no paths
of a development machine in help texts, ``agvplan algos`` and the report templates."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from cli_run import command_tree, run_cli

SRC = Path(__file__).resolve().parents[1] / "src" / "agvplan"
#: internal references: issue numbers and absolute paths of a development machine.
INTERNAL = re.compile(r"issue [0-9]|/work/|/root/", re.IGNORECASE)
#: users have no SPEC.md either.
SPEC = re.compile(r"SPEC [0-9]")
#: modules whose strings become report.md (paper, scale, bench report, terminal demo).
REPORT_MODULES = ["experiments/paper.py", "experiments/scale.py", "bench/report.py",
                  "viz/report.py", "cli/terminal_demo.py"]


def _bad(text: str) -> list[str]:
    return [m.group(0) for pat in (INTERNAL, SPEC) for m in pat.finditer(text)]


def test_the_patterns_catch_what_they_should():
    assert _bad("also run it (issue 3 point 4)") == ["issue 3"]
    assert _bad("see /work/shared/data and /root/x") == ["/work/", "/root/"]
    assert _bad("reserve starts (SPEC 8.3)") == ["SPEC 8"]
    assert _bad("SPEC.yaml --out DIR; an issue with the map") == []


def test_every_help_text_names_only_what_users_have(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "300")  # no rich wrapping inside a reference
    paths = [list(p) for p in command_tree()]
    assert len(paths) > 10
    for path in paths:
        code, out, err = run_cli([*path, "--help"], capsys)
        assert code == 0, (path, err)
        assert _bad(out) == [], (path, _bad(out))


def test_algos_output_names_only_what_users_have(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "300")
    code, out, err = run_cli(["algos"], capsys)
    assert code == 0 and "iaca-adpa" in out, err
    assert _bad(out) == []


def _strings(path: Path) -> list[tuple[int, str]]:
    """String constants of a module except docstrings (what it prints or writes)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)}
    return [(n.lineno, n.value) for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs]


@pytest.mark.parametrize("module", REPORT_MODULES)
def test_report_templates_name_only_what_users_have(module):
    strings = _strings(SRC / module)
    assert strings
    bad = [(line, text[:80]) for line, text in strings if _bad(text)]
    assert bad == []


def test_no_string_of_the_package_names_an_issue_or_a_development_path():
    bad = [(str(p.relative_to(SRC)), line, text[:80])
           for p in sorted(SRC.rglob("*.py")) for line, text in _strings(p) if INTERNAL.search(text)]
    assert bad == []


def test_shipped_specs_name_no_issue_or_development_path():
    specs = Path(__file__).resolve().parents[1] / "benchmarks" / "specs"
    files = sorted(specs.glob("*.yaml"))
    assert files
    for f in files:
        assert INTERNAL.findall(f.read_text(encoding="utf-8")) == [], f.name
