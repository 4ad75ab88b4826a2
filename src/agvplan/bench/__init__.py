"""Experiments at scale: YAML specs, a Dask runner, a resumable SQLite store and reports (issue 6).

>>> from agvplan.bench import load_spec, run_experiment        # doctest: +SKIP
>>> exp = load_spec("benchmarks/specs/quick.yaml")              # doctest: +SKIP
>>> run_experiment(exp, "out/quick", workers=2)                 # doctest: +SKIP
"""

from agvplan.bench.runner import RunSummary, run_experiment
from agvplan.bench.spec import Experiment, RunSpec, load_spec, run_key
from agvplan.bench.store import Store, export_results

__all__ = [
    "Experiment",
    "RunSpec",
    "RunSummary",
    "Store",
    "export_results",
    "load_spec",
    "run_experiment",
    "run_key",
]
