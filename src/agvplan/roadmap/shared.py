"""Where the official material (LIF and VDA 5050 schemas) is read from: the shared data folder.

Looked up in ``$AGVPLAN_SHARED_DATA``, then beside the checkout (``<repo>/../shared/data``),
then beside the current folder (``../shared/data``). The schemas are not copied into the package.
"""

from __future__ import annotations

import os
from pathlib import Path

from agvplan.errors import InputError

__all__ = ["shared_candidates", "shared_file"]


def shared_candidates() -> list[Path]:
    """Candidate ``shared/data`` folders, in lookup order."""
    out = []
    env = os.environ.get("AGVPLAN_SHARED_DATA")
    if env:
        out.append(Path(env))
    here = Path(__file__).resolve()
    if len(here.parents) > 4:
        out.append(here.parents[4] / "shared" / "data")
    out.append(Path.cwd().parent / "shared" / "data")
    out.append(Path.cwd() / "shared" / "data")
    return out


def shared_file(*parts: str) -> Path:
    """The first existing ``<shared>/<parts>``; :class:`InputError` naming the lookup if none."""
    for root in shared_candidates():
        p = root.joinpath(*parts)
        if p.exists():
            return p
    raise InputError(
        f"cannot find {'/'.join(parts)} in the shared data folder "
        "(set AGVPLAN_SHARED_DATA to the folder holding lif/ and vda5050/)"
    )
