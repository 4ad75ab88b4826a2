"""Shared pytest fixtures for the agvplan test suite."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def _shared_data_dir() -> Path | None:
    """``/work/shared/data`` next to the checkout, else ``$AGVPLAN_SHARED_DATA``, else ``None``."""
    here = Path(__file__).resolve().parents[2] / "shared" / "data"
    if here.is_dir():
        return here
    env = os.environ.get("AGVPLAN_SHARED_DATA")
    if env and Path(env).is_dir():
        return Path(env)
    return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared benchmark data folder (maps, scen files); skips the test when it is absent."""
    root = _shared_data_dir()
    if root is None:
        pytest.skip(
            "shared data folder not found: expected <checkout>/../shared/data "
            "or the environment variable AGVPLAN_SHARED_DATA"
        )
    return root
