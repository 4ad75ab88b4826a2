"""League of Robot Runners (LoRR) problem files: reading, and the output JSON's path strings.

A problem is a JSON file naming a map (MovingAI ``type octile`` format, ``@``/``T`` blocked,
``.``/``E``/``S`` free), an agent file (count, then one start location a line) and a task file
(count, then one task a line: its errand locations, comma separated, to be visited in order);
locations are LoRR's linear ``row * width + col``. ``#`` lines are comments. Field names and
defaults follow the Start-Kit's ``Input_Output_Format.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agvplan.errors import InputError
from agvplan.io.textfile import read_json_file

__all__ = ["DelayConfig", "LorrProblem", "decode_path", "encode_path", "read_map", "read_problem"]

#: Action letters of the output path strings: LoRR's MAPF_T letters, and (rotation off) the
#: four compass moves ``>`` east, ``v`` south, ``<`` west, ``^`` north.
ROTATION_LETTERS = ("F", "R", "C", "W")
MOVE_LETTERS = (">", "v", "<", "^", "W")


@dataclass
class DelayConfig:
    """LoRR's ``delayConfig`` (Input_Output_Format.md): event and duration models."""

    seed: int = 0
    minDelay: int = 1
    maxDelay: int = 1
    eventModel: str = "bernoulli"
    pDelay: float = 0.0
    durationModel: str = "uniform"
    gaussMeanRatio: float = 0.5
    gaussStdRatio: float = 0.22


@dataclass
class LorrProblem:
    """A loaded problem: the free cells, starts and task errand lists, and the run settings."""

    name: str
    free: np.ndarray  # bool (rows, cols)
    starts: np.ndarray  # int32 (team,)
    tasks: list[list[int]]
    team_size: int
    num_tasks_reveal: float = 1.0
    agent_counter: int = 10
    agent_size: float = 1.0
    delay: DelayConfig = field(default_factory=DelayConfig)

    @property
    def rows(self) -> int:
        """Map height."""
        return int(self.free.shape[0])

    @property
    def cols(self) -> int:
        """Map width."""
        return int(self.free.shape[1])

    def pool_size(self) -> int:
        """How many tasks the pool holds at every step: ``numTasksReveal * teamSize``."""
        return max(1, int(self.num_tasks_reveal * self.team_size))


def read_map(path: Path) -> np.ndarray:
    """A MovingAI map as a boolean array of traversable cells."""
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise InputError(f"cannot read map {path}: {exc.strerror or exc}") from None
    head: dict[str, str] = {}
    k = 0
    while k < len(lines) and lines[k].strip().lower() != "map":
        parts = lines[k].split()
        if len(parts) == 2:
            head[parts[0].lower()] = parts[1]
        k += 1
    try:
        rows, cols = int(head["height"]), int(head["width"])
    except (KeyError, ValueError):
        raise InputError(f"map {path}: missing or bad height/width header") from None
    body = lines[k + 1 : k + 1 + rows]
    if k >= len(lines) or len(body) < rows or any(len(b) < cols for b in body):
        raise InputError(f"map {path}: expected {rows} rows of {cols} cells")
    grid = np.array([[ch in ".ESGW" for ch in b[:cols]] for b in body], dtype=bool)
    return grid


def _data_lines(path: Path, what: str) -> list[str]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"cannot read {what} file {path}: {exc.strerror or exc}") from None
    return [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]


def _ints(line: str, path: Path) -> list[int]:
    try:
        return [int(tok) for tok in line.split(",") if tok.strip()]
    except ValueError:
        raise InputError(f"{path}: expected comma-separated integers, got {line!r}") from None


def _check_cells(cells: list[int], free: np.ndarray, path: Path, what: str) -> None:
    flat = free.ravel()
    for c in cells:
        if c < 0 or c >= flat.size:
            raise InputError(f"{path}: {what} location {c} is outside the map")
        if not flat[c]:
            raise InputError(f"{path}: {what} location {c} is on an obstacle")


def _delay(cfg: Any, path: Path) -> DelayConfig:
    if cfg is None:
        return DelayConfig()
    if not isinstance(cfg, dict):
        raise InputError(f"{path}: delayConfig must be an object")
    known = DelayConfig.__dataclass_fields__
    out = DelayConfig(**{k: v for k, v in cfg.items() if k in known})
    if out.eventModel not in ("bernoulli", "poisson"):
        raise InputError(f"{path}: delayConfig.eventModel must be bernoulli or poisson")
    if out.durationModel not in ("uniform", "gaussian"):
        raise InputError(f"{path}: delayConfig.durationModel must be uniform or gaussian")
    if out.minDelay < 0 or out.maxDelay < out.minDelay or not 0.0 <= out.pDelay <= 1.0:
        raise InputError(f"{path}: delayConfig needs 0 <= minDelay <= maxDelay and 0 <= pDelay <= 1")
    return out


def read_problem(path: str | Path) -> LorrProblem:
    """Read a LoRR problem JSON and the files it names (relative to its folder)."""
    p = Path(path)
    data = read_json_file(p, "problem")
    if not isinstance(data, dict):
        raise InputError(f"problem {p}: expected a JSON object")
    for key in ("mapFile", "agentFile", "taskFile", "teamSize"):
        if key not in data:
            raise InputError(f"problem {p}: missing {key!r}")
    base = p.parent
    free = read_map(base / data["mapFile"])
    team = data["teamSize"]
    if not isinstance(team, int) or team < 1:
        raise InputError(f"problem {p}: teamSize must be a positive integer")
    apath = base / data["agentFile"]
    alines = _data_lines(apath, "agent")
    if not alines or _ints(alines[0], apath)[0] < team or len(alines) - 1 < team:
        raise InputError(f"{apath}: fewer than teamSize={team} agents")
    starts = [_ints(ln, apath)[0] for ln in alines[1 : team + 1]]
    _check_cells(starts, free, apath, "start")
    if len(set(starts)) != len(starts):
        raise InputError(f"{apath}: two agents start on the same location")
    tpath = base / data["taskFile"]
    tlines = _data_lines(tpath, "task")
    tasks = [_ints(ln, tpath) for ln in tlines[1:]]
    tasks = [t for t in tasks if t]
    if not tasks:
        raise InputError(f"{tpath}: no tasks")
    for t in tasks:
        _check_cells(t, free, tpath, "task")
    counter = int(data.get("agentCounter", 10))
    if counter < 1:
        raise InputError(f"problem {p}: agentCounter must be at least 1")
    return LorrProblem(
        name=p.stem,
        free=free,
        starts=np.asarray(starts, dtype=np.int32),
        tasks=tasks,
        team_size=team,
        num_tasks_reveal=float(data.get("numTasksReveal", 1.0)),
        agent_counter=counter,
        agent_size=float(data.get("agentSize", 1.0)),
        delay=_delay(data.get("delayConfig"), p),
    )


def encode_path(start: tuple[int, int, int], actions: list[int], letters: tuple[str, ...],
                segment: int) -> str:
    """LoRR's compressed path string: segments of ``segment`` steps, each
    ``[(t,row,col,ori,0):(A d,A d,...)]`` with run-length encoded action letters.

    ``start`` is ``(row, col, ori)`` at step 0; the snapshot of every segment is written as the
    state at its first step."""
    return "".join(
        _segment(t0, snap, actions[t0 : t0 + segment], letters)
        for t0, snap in _snapshots(start, actions, letters, segment)
    )


def _snapshots(start, actions, letters, segment):
    r, c, o = start
    out = []
    for t, a in enumerate(actions):
        if t % segment == 0:
            out.append((t, (r, c, o)))
        r, c, o = _apply(r, c, o, a, letters)
    return out


def _apply(r: int, c: int, o: int, a: int, letters: tuple[str, ...]) -> tuple[int, int, int]:
    dr, dc = ((0, 1), (1, 0), (0, -1), (-1, 0))[o if letters is ROTATION_LETTERS else min(a, 3)]
    if letters is ROTATION_LETTERS:
        if a == 0:
            return r + dr, c + dc, o
        if a in (1, 2):
            return r, c, (o + (1 if a == 1 else 3)) % 4
        return r, c, o
    if a < 4:
        return r + dr, c + dc, a
    return r, c, o


def _segment(t0: int, snap: tuple[int, int, int], acts: list[int], letters: tuple[str, ...]) -> str:
    runs: list[list[int]] = []
    for a in acts:
        if runs and runs[-1][0] == a:
            runs[-1][1] += 1
        else:
            runs.append([a, 1])
    body = ",".join(f"{letters[a]} {d}" for a, d in runs)
    return f"[({t0},{snap[0]},{snap[1]},{snap[2]},0):({body})]"


def decode_path(text: str) -> tuple[tuple[int, int, int], list[str]]:
    """Inverse of :func:`encode_path` as ``((row, col, ori) at step 0, one letter per step)``;
    raises :class:`InputError` on a malformed string."""
    letters: list[str] = []
    start: tuple[int, int, int] | None = None
    rest = text
    while rest:
        if not rest.startswith("[(") or "):(" not in rest or ")]" not in rest:
            raise InputError(f"bad path segment: {rest[:40]!r}")
        head, rest2 = rest[2:].split("):(", 1)
        body, rest = rest2.split(")]", 1)
        vals = [int(v) for v in head.split(",")]
        if start is None:
            start = (vals[1], vals[2], vals[3])
        for run in body.split(",") if body else []:
            a, d = run.split()
            letters.extend([a] * int(d))
    if start is None:
        raise InputError("empty path string")
    return start, letters
