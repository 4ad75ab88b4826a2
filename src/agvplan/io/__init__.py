"""Readers and writers for map, scenario and result files."""

from agvplan.io.maps import load_map
from agvplan.io.movingai import ScenRow, read_movingai_map, read_scen, write_movingai_map

__all__ = ["ScenRow", "load_map", "read_movingai_map", "read_scen", "write_movingai_map"]
