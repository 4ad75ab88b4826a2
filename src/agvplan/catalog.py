"""The catalogue of typed option records: every :class:`~agvplan.options.Options` section that
agvplan takes (``window``, ``pso``, ``execution``, ...), for ``agvplan algos`` and the docs.

Each record is taken by the API, by the YAML section of its name and by ``--set SECTION.NAME=VALUE``.
"""

from __future__ import annotations

from typing import Any, Literal, get_args, get_origin

from pydantic import BaseModel

from agvplan.dynamic.config import WindowConfig
from agvplan.fleet.config import FleetConfig
from agvplan.fleet.execute import ExecutionConfig
from agvplan.options import describe_options
from agvplan.planners.pso import PSOParams

__all__ = ["describe_records", "option_records"]


def option_records() -> dict[str, type[BaseModel]]:
    """The typed option records by section name (``window``, ``pso``, ``execution``, ...).

    Each is taken by the API, by the YAML section of that name and by ``--set SECTION.NAME=VALUE``.

    >>> sorted(option_records())[:2]
    ['execution', 'fleet']
    """
    return {
        "window": WindowConfig,
        "pso": PSOParams,
        "execution": ExecutionConfig,
        "fleet": FleetConfig,
    }


def describe_records() -> list[dict[str, Any]]:
    """Every option record as ``{"name", "kind": "options", "description", "params"}``.

    A field that is itself a record (``window.pso``) names its section as its default.

    >>> rows = {r["name"]: r for r in describe_records()}
    >>> [p["default"] for p in rows["window"]["params"] if p["name"] == "radius"]
    [3]
    """
    sections = {model: name for name, model in option_records().items()}
    out = []
    for name, model in option_records().items():
        params = describe_options(model)
        for p in params:
            ann = model.model_fields[p["name"]].annotation
            if get_origin(ann) is Literal:
                p["type"] = "|".join(str(a) for a in get_args(ann))
            default = p["default"]
            if isinstance(default, BaseModel):
                p["default"] = f"section {sections.get(type(default), p['name'])}.*"
        doc = (model.__doc__ or "").strip().splitlines()
        out.append({"name": name, "kind": "options", "description": doc[0] if doc else "",
                    "params": params})
    return out
