"""Memory of a colony on a large map (issue 12, point 2): what the engine allocates per cell.

Peak resident memory (VmHWM) of a fresh process that plans once on an all-free map, for two map sizes;
the difference over the difference in cells is the cost per cell (the process's fixed part,
numba and the libraries, cancels). Before the sparse tables it was about 850 bytes per cell
(3.4 GB on 2000x2000); the bound below keeps a 2000x2000 run under 1 GB.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

_CHILD = """
import json, sys
import numpy as np
import agvplan
from agvplan.grid import GridMap
side = int(sys.argv[1])
grid = GridMap(np.zeros((side, side), dtype=bool), "free")
r = agvplan.plan(grid, (0, 0), (side - 1, side - 1), "iaca-adpa", seed=0, iterations=1,
                 max_ant_steps=50)
# VmHWM: this process's peak; ru_maxrss would also count the parent's size before exec
hwm = next(line for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(json.dumps({"peak_kb": int(hwm.split()[1]), "status": r.status.value}))
"""


def _peak_bytes(side: int) -> int:
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(side)], capture_output=True,
                          text=True, timeout=300, check=True)
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["status"] == "timeout"  # 50 moves cannot reach the far corner
    return int(out["peak_kb"]) * 1024


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc/self/status")
def test_colony_memory_per_cell_on_a_large_free_map():
    small, large = 200, 800
    per_cell = (_peak_bytes(large) - _peak_bytes(small)) / (large**2 - small**2)
    assert 0 < per_cell < 220, per_cell
