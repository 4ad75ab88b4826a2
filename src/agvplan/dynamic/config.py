"""The scroll window's options as one typed record (SPEC 7.1-7.4).

:class:`WindowConfig` is taken by :class:`~agvplan.dynamic.window.ScrollWindow`, by
:func:`~agvplan.dynamic.simulate.simulate`, by a scenario file's ``window:`` section and by
``agvplan simulate --set window.radius=4`` (the PSO local planner's options as ``pso.*``).

>>> cfg = WindowConfig(radius=4)
>>> cfg.resolved_horizon, cfg.resolved_side_wait_limit, cfg.resolved_safety_memory
(4, 8, 4)
>>> window_config({"window": {"horizon": 2}}).horizon
2
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import Field

from agvplan.options import Options, build_options
from agvplan.planners.pso import PSOParams

__all__ = ["WindowConfig", "window_config"]


class WindowConfig(Options):
    """Scroll-window settings; [R] marks a rule added beyond the paper.

    SPEC 7.1-7.3.
    """

    radius: int = Field(3, ge=1, le=50, description="window radius R (Chebyshev distance)")
    horizon: int | None = Field(None, ge=1, le=100,
                                description="prediction horizon H (default: R)")
    side_wait_limit: int | None = Field(
        None, ge=0, le=1000,
        description="consecutive side waits before head-on handling (default: 2R)")
    pso: PSOParams = Field(PSOParams(), description="PSO local planner (section pso.*)")
    cautious: bool = Field(
        True, description="an obstacle seen for the first time may step anywhere next step")
    defer_unknown: bool = Field(
        True, description="[R] answer a non-imminent conflict with a newly seen obstacle "
        "once its velocity is estimated")
    pass_first: bool = Field(
        True, description="[R] do not wait for an obstacle predicted to stop on the route; "
        "pass its stop cell first")
    safety_field: bool = Field(
        True, description="[R] keep a protective field around moving obstacles: never enter a "
        "cell one occupies or can reach in one step; off: the paper's literal window")
    safety_memory: int | None = Field(
        None, ge=0, le=1000,
        description="[R] steps an obstacle keeps its field after it was last seen moving "
        "(default: R)")

    @property
    def resolved_horizon(self) -> int:
        """H, with its default R."""
        return self.radius if self.horizon is None else self.horizon

    @property
    def resolved_safety_memory(self) -> int:
        """The protective field's memory, with its default R."""
        return self.radius if self.safety_memory is None else self.safety_memory

    @property
    def resolved_side_wait_limit(self) -> int:
        """The side-wait limit, with its default 2R."""
        return 2 * self.radius if self.side_wait_limit is None else self.side_wait_limit


def window_config(
    sections: Mapping[str, Mapping[str, Any]] | None = None,
    base: WindowConfig | Mapping[str, Any] | None = None,
) -> WindowConfig:
    """A :class:`WindowConfig` from ``base`` overridden by ``sections["window"]`` and
    ``sections["pso"]`` (the form :func:`agvplan.options.parse_assignments` returns).

    Raises :class:`~agvplan.errors.InputError` naming ``window.NAME`` or ``pso.NAME``.
    """
    sections = sections or {}
    cfg = build_options(WindowConfig, "window", base, sections.get("window"))
    if sections.get("pso"):
        pso = build_options(PSOParams, "pso", cfg.pso, sections["pso"])
        cfg = cfg.model_copy(update={"pso": pso})
    return cfg
