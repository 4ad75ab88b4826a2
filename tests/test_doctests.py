"""The numpydoc examples of the public functions run as doctests (issue 10 point 7).

Each listed module's examples must all pass, and together they must be at least ten.
"""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = (
    "agvplan",
    "agvplan.api",
    "agvplan.catalog",
    "agvplan.metrics",
    "agvplan.options",
    "agvplan.result",
    "agvplan.planners.base",
    "agvplan.planners.astar",
    "agvplan.planners.shortest",
    "agvplan.dynamic.config",
    "agvplan.dynamic.simulate",
    "agvplan.fleet.execute",
    "agvplan.bench.spec",
    "agvplan.protocol",
)


def _run(name: str) -> doctest.TestResults:
    module = importlib.import_module(name)
    return doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                           verbose=False, report=False)


@pytest.mark.parametrize("name", MODULES)
def test_examples_pass(name):
    res = _run(name)
    assert res.attempted > 0, f"{name} has no examples"
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples of {name} failed"


def test_at_least_ten_examples():
    total = sum(_run(name).attempted for name in MODULES)
    assert total >= 10 * 2, total  # examples count their statements; >= 10 functions
    functions = 0
    for name in MODULES:
        finder = doctest.DocTestFinder()
        functions += sum(1 for t in finder.find(importlib.import_module(name)) if t.examples)
    assert functions >= 10, functions
