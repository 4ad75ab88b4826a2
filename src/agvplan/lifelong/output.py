"""A lifelong run as LoRR's output JSON (``Input_Output_Format.md``, output keys)."""

from __future__ import annotations

from typing import Any

from agvplan.lifelong.engine import LifelongRun
from agvplan.lifelong.problem import MOVE_LETTERS, ROTATION_LETTERS, encode_path

__all__ = ["output_json"]


def output_json(run: LifelongRun, segment: int = 1000) -> dict[str, Any]:
    """The LoRR output keys of ``run``: ``numTaskFinished``, ``sumOfCost`` (actions other than
    waiting), ``makespan`` (steps simulated), ``errors`` (always empty: the engine's steps are
    conflict-free), ``events`` ``[step, agent, task, errands done]``, ``tasks`` ``[id, release,
    [row, col, ...]]`` and ``actualPaths`` (compressed path strings; with rotation off the action
    letters are the compass moves ``> v < ^`` and ``W``)."""
    p = run.problem
    cols = p.cols
    letters = ROTATION_LETTERS if run.opts.rotation else MOVE_LETTERS
    paths = [
        encode_path((int(s) // cols, int(s) % cols, 0), acts, letters, segment)
        for s, acts in zip(p.starts.tolist(), run.actions, strict=True)
    ]
    tasks = [[t.id, t.release, [v for e in t.errands for v in (e // cols, e % cols)]]
             for t in run.tasks.values()]
    return {
        "actionModel": "MAPF_T" if run.opts.rotation else "MAPF",
        "teamSize": p.team_size,
        "numTaskFinished": run.finished,
        "sumOfCost": run.cost,
        "makespan": run.steps,
        "errors": [],
        "events": run.events,
        "tasks": tasks,
        "actualPaths": paths,
        "start": [[int(s) // cols, int(s) % cols, "E"] for s in p.starts.tolist()],
        "delayIntervals": run.delay_intervals,
        "outputSegmentSize": segment,
    }
