"""Experiments: the paper's section 6 end to end (:mod:`.paper`) and larger maps (:mod:`.scale`)."""

from agvplan.experiments.paper import (
    ALGORITHMS,
    QUICK_MAPS,
    RESULT_COLUMNS,
    SUMMARY_COLUMNS,
    PaperConfig,
    Run,
    Variant,
    ablation_variants,
    protocol_params,
    run_paper,
    summarize,
)

__all__ = [
    "ALGORITHMS",
    "QUICK_MAPS",
    "RESULT_COLUMNS",
    "SUMMARY_COLUMNS",
    "PaperConfig",
    "Run",
    "Variant",
    "ablation_variants",
    "protocol_params",
    "run_paper",
    "summarize",
]
