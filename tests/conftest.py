"""Shared pytest fixtures for the agvplan test suite."""

from __future__ import annotations

from pathlib import Path

import pytest

from oracles import shared_data_dir


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared benchmark data folder (maps, scen files); skips the test when it is absent."""
    root = shared_data_dir()
    if root is None:
        pytest.skip(
            "shared data folder not found: expected <checkout>/../shared/data "
            "or the environment variable AGVPLAN_SHARED_DATA"
        )
    return root


@pytest.fixture
def shared_env(shared_data: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The shared data folder, also exported as ``$AGVPLAN_SHARED_DATA`` (benchmark specs name
    their maps through it)."""
    monkeypatch.setenv("AGVPLAN_SHARED_DATA", str(shared_data))
    return shared_data
