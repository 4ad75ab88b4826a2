"""The package's shape (issue 10 point 7): no import cycles (imports inside functions count),
no private names imported across modules, no function over 120 lines, the core never imports
``cli`` or ``viz``. Read from the source with :mod:`ast`, independently of the code under test.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
#: Functions allowed beyond 120 lines: the compiled kernels' entry points (the colony's chunk and
#: LaCAM*'s search), each one numba function.
LONG_OK = {("agvplan.planners.aco.engine", "colony_chunk"),  # compiled kernel entry points
           ("agvplan.fleet.lacam", "lacam_kernel")}
#: Private names allowed across modules (none; listed so that no new one slips in).
PRIVATE_OK: set[str] = set()


def _modules() -> dict[str, ast.Module]:
    out = {}
    for p in SRC.rglob("*.py"):
        name = ".".join(p.relative_to(SRC).with_suffix("").parts).removesuffix(".__init__")
        out[name] = ast.parse(p.read_text(encoding="utf-8"))
    return out


def _imports(mods: dict[str, ast.Module]) -> dict[str, set[str]]:
    """Module -> the package modules it imports (``from pkg import sub`` names ``pkg.sub``)."""
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, tree in mods.items():
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                subs = [f"{node.module}.{a.name}" for a in node.names
                        if f"{node.module}.{a.name}" in mods]
                targets = subs if len(subs) == len(node.names) else [*subs, node.module]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                # importing a.b.c runs the package inits a.b (and a, imported first of all)
                parts = t.split(".")
                chain = [".".join(parts[:k]) for k in range(2, len(parts) + 1)]
                edges[m] |= {c for c in chain
                             if c in mods and c != m and not m.startswith(c + ".")}
    return edges


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        stack.append(v)
        for w in sorted(edges[v]):
            if state.get(w) == 1:
                return stack[stack.index(w):] + [w]
            if w not in state and (found := visit(w)):
                return found
        stack.pop()
        state[v] = 2
        return None

    for v in sorted(edges):
        if v not in state and (found := visit(v)):
            return found
    return None


def test_no_import_cycles():
    assert _cycle(_imports(_modules())) is None


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_no_private_names_across_modules():
    bad = []
    for m, tree in _modules().items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(
                    "agvplan"):
                bad += [f"{m}: {node.module}.{a.name}" for a in node.names
                        if a.name.startswith("_") and a.name != "__version__"]
    assert set(bad) <= PRIVATE_OK, sorted(set(bad) - PRIVATE_OK)


def test_no_function_over_120_lines():
    long = []
    for m, tree in _modules().items():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = (node.end_lineno or node.lineno) - node.lineno + 1
                if n > 120 and (m, node.name) not in LONG_OK:
                    long.append(f"{m}.{node.name}: {n} lines")
    assert not long, long


def test_core_never_imports_cli_or_viz():
    edges = _imports(_modules())
    bad = [(m, t) for m, ts in edges.items() for t in ts
           if not m.startswith(("agvplan.cli", "agvplan.viz", "agvplan.__main__"))
           and t.startswith(("agvplan.cli", "agvplan.viz"))]
    assert not bad, bad
