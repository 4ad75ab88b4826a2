"""Roadmap maps (LIF, openTCS, grids in metres) and time-aware fleet planning on them (issue 14).

>>> from agvplan.roadmap import load_roadmap, plan_roadmap_fleet  # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from agvplan.errors import InputError
from agvplan.roadmap.graph import RoadEdge, Roadmap, RoadNode, grid_node_id, roadmap_from_grid
from agvplan.roadmap.lif import dump_lif, load_lif, roadmap_to_lif
from agvplan.roadmap.opentcs import load_opentcs

__all__ = [
    "RoadEdge",
    "RoadNode",
    "Roadmap",
    "dump_lif",
    "grid_node_id",
    "is_roadmap_file",
    "load_lif",
    "load_opentcs",
    "load_roadmap",
    "roadmap_from_grid",
    "roadmap_to_lif",
]


def is_roadmap_file(path: str | Path) -> bool:
    """Whether ``path`` names a LIF (``.lif``, or ``.json`` with ``layouts``) or openTCS (``.xml``) file."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".lif", ".xml"):
        return True
    if suffix == ".json" and p.is_file():
        head = p.read_text(encoding="utf-8", errors="replace")[:4096]
        return '"layouts"' in head or '"metaInformation"' in head
    return False


def load_roadmap(path: str | Path) -> Roadmap:
    """Read a LIF 1.0 file (``.lif``/``.json``) or an openTCS plant model (``.xml``)."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"roadmap file {p} does not exist")
    if p.suffix.lower() == ".xml":
        return load_opentcs(p)
    if is_roadmap_file(p):
        return load_lif(p)
    raise InputError(f"{p}: not a LIF (.lif, .json) or openTCS (.xml) file")
