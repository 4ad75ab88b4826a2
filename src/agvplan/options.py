"""Typed option records, and the ``section.key=value`` overrides that set them.

Every group of options that a part of agvplan takes (a planner's parameters, the scroll window,
fleet planning, execution, ...) is one pydantic model derived from :class:`Options`: unknown
names are errors, numbers must be numbers, and each field carries its default and a one-line
meaning (its ``description``), which ``agvplan algos`` lists. The same record is taken by the
API, by a YAML section of the same name and by the CLI's ``--set section.key=value``.

>>> from pydantic import Field
>>> class Demo(Options):
...     radius: int = Field(3, ge=1, description="window radius R")
>>> parse_assignments(["demo.radius=4"])
{'demo': {'radius': 4}}
>>> build_options(Demo, "demo", {"radius": 5}, {"radius": 4}).radius
4
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, TypeVar, get_args

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator

from agvplan.errors import InputError

__all__ = ["Options", "build_options", "describe_options", "parse_assignments", "validation_message"]

T = TypeVar("T", bound="Options")


class Options(BaseModel):
    """Base of every option record: unknown names are errors, and numbers must be numbers
    (``True`` is not a count, ``"5"`` not a radius; numpy scalars are accepted as the numbers
    they are)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    @field_validator("*", mode="before")
    @classmethod
    def _numbers_are_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, np.generic):
            value = value.item()
        field = cls.model_fields.get(info.field_name or "")
        if field is None:
            return value
        kinds = get_args(field.annotation) or (field.annotation,)
        numeric = any(k in (int, float) for k in kinds)
        if numeric and isinstance(value, bool) and bool not in kinds:
            raise ValueError("expected a number, not a boolean")
        if numeric and isinstance(value, str) and str not in kinds:
            raise ValueError("expected a number, not a string")
        return value


def validation_message(owner: str, exc: ValidationError) -> str:
    """One line naming the first invalid field of ``owner`` (a section or algorithm name)."""
    err = exc.errors()[0]
    field = ".".join(str(p) for p in err.get("loc", ())) or "?"
    if err.get("type") == "extra_forbidden":
        return f"unknown option {owner}.{field}"
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
    return f"option {owner}.{field}: {msg} (got {err.get('input')!r})"


def describe_options(model: type[BaseModel]) -> list[dict[str, Any]]:
    """Each field of ``model`` as ``{"name", "default", "type", "help"}``."""
    rows = []
    for name, f in model.model_fields.items():
        ann = f.annotation
        rows.append(
            {
                "name": name,
                "default": f.default,
                "type": getattr(ann, "__name__", str(ann)).replace("typing.", ""),
                "help": f.description or "",
            }
        )
    return rows


def parse_assignments(assignments: Iterable[str]) -> dict[str, dict[str, Any]]:
    """``["window.radius=4", "fleet.w_max=20"]`` -> ``{"window": {"radius": 4}, ...}``.

    Values are read as YAML scalars (``4`` an int, ``0.5`` a float, ``true`` a bool, ``null``
    None, anything else a string). :class:`InputError` on a malformed assignment.
    """
    out: dict[str, dict[str, Any]] = {}
    for text in assignments:
        key, sep, raw = text.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not section or not name or "." in name:
            raise InputError(f"--set expects SECTION.NAME=VALUE, got {text!r}")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        out.setdefault(section, {})[name] = value
    return out


def build_options(model: type[T], section: str, *sources: Mapping[str, Any] | T | None) -> T:
    """The ``model`` record from ``sources`` merged left to right (later ones win).

    Each source is a mapping, an instance of ``model`` (only its explicitly set fields count) or
    None. Invalid or unknown fields raise :class:`InputError` naming ``section.field``.
    """
    merged: dict[str, Any] = {}
    for src in sources:
        if src is None:
            continue
        if isinstance(src, BaseModel):
            merged.update(src.model_dump(exclude_unset=True))
        else:
            merged.update(src)
    try:
        return model(**merged)
    except ValidationError as exc:
        raise InputError(validation_message(section, exc)) from None
