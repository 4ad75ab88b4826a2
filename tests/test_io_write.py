"""Writers round-trip through the readers, and the atomic helper leaves nothing half-written."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

import agvplan
from agvplan.io import write_movingai_map
from agvplan.io.atomic import atomic_path, atomic_write_text
from agvplan.io.matrix import write_matrix_text


@pytest.mark.parametrize("writer,suffix", [(write_matrix_text, ".txt"), (None, ".map")])
def test_written_maps_read_back_identically(tmp_path, writer, suffix):
    rng = np.random.default_rng(5)
    blocked = rng.random((7, 11)) < 0.3
    out = tmp_path / f"m{suffix}"
    if writer is None:
        write_movingai_map(agvplan.GridMap(blocked, "m"), out)
    else:
        writer(blocked, out)
    back = agvplan.load_map(out)
    assert back.blocked.shape == (7, 11)
    assert np.array_equal(back.blocked, blocked)


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "a.json"
    atomic_write_text(target, "old\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half", encoding="utf-8")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]  # no temp file left


def test_atomic_write_gives_the_usual_mode(tmp_path):
    umask = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "b.txt", "x")
    finally:
        os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
