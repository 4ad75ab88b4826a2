"""The lifelong container terminal: quay cranes working for hours, AGVs serving them (issue 13).

Layout: :func:`agvplan.fleet.terminal.make_terminal` (4-connected, three buffer lanes so that
every AGV has a depot). One step is one second (a 4 m cell at about 4 m/s; WSC 2025: 4.5 m/s).

Quay cranes follow the WSC 2025 port model (``shared/data/terminal``, ``qc.py``): a crane's own
work per container is 35 s + 75 s (restoring, then discharging or restoring-to-load), so a crane
hands a container to or takes one from an AGV at most every 110 s: 32.7 moves per hour is the
crane's own ceiling. Each crane keeps ``lookahead`` jobs open; a job is a *discharge* (crane ->
block: the AGV waits at the crane's point until the container is ready, then takes it to a bay of
a random block) or a *loading* (block -> crane). Each yard block has one yard crane that stacks or
unstacks in 90 s, one AGV at a time. Jobs go to AGVs by the min-cost matching assigner on travel
times, re-run whenever a job appears or an AGV becomes free; idle AGVs go back to their depots.

Every step, PIBT (:func:`agvplan.lifelong.kernels.pibt_step`) moves all vehicles at once; AGVs
in service or delayed hold their cells; *manned vehicles* drive their own random routes along the
driving lanes with the highest priority, so the AGVs around them sense them and give way (PIBT
pushes them aside). Delays: LoRR's Bernoulli model per AGV. Collisions (two vehicles on one cell
or swapping cells) are counted independently from the tracks; a *deadlock* is an AGV that has a
job, is neither in service nor waiting for a crane, and has not moved for ``stuck_s`` seconds.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pydantic import Field

from agvplan.fleet.terminal import TerminalLayout, make_terminal
from agvplan.lifelong.assign import assign_tasks
from agvplan.lifelong.delays import DelayModel
from agvplan.lifelong.distances import DistanceTables
from agvplan.lifelong.kernels import neighbour_table, pibt_step
from agvplan.lifelong.problem import DelayConfig
from agvplan.options import Options

__all__ = ["TerminalOptions", "TerminalRow", "run_terminal", "sweep", "write_throughput_csv"]

CSV_COLUMNS = ("agvs", "seed", "moves_per_qc_hour", "utilisation", "delay_cost", "collisions",
               "deadlocks")


class TerminalOptions(Options):
    """Options of the lifelong terminal (section ``terminal``)."""

    hours: float = Field(1.0, gt=0, description="simulated hours")
    cranes: int = Field(4, ge=1, description="quay cranes")
    blocks: int = Field(8, ge=1, description="yard blocks")
    qc_restore_s: int = Field(35, ge=0, description="crane restoring time per container (WSC)")
    qc_move_s: int = Field(75, ge=0, description="crane discharging / restoring-to-load time (WSC)")
    yc_s: int = Field(90, ge=1, description="yard crane stack or unstack time (WSC)")
    lookahead: int = Field(2, ge=1, description="open jobs per quay crane")
    loading_share: float = Field(0.5, ge=0, le=1, description="share of loading jobs")
    manned: int = Field(2, ge=0, description="manned vehicles on the driving lanes")
    p_delay: float = Field(0.002, ge=0, le=1, description="AGV delay probability per second")
    delay_min_s: int = Field(5, ge=0, description="shortest delay")
    delay_max_s: int = Field(20, ge=0, description="longest delay")
    stuck_s: int = Field(600, ge=1, description="seconds without moving that count as a deadlock")


@dataclass
class TerminalRow:
    """One run's figures (``throughput.csv`` columns first)."""

    agvs: int
    seed: int
    moves_per_qc_hour: float
    utilisation: float
    delay_cost: float
    collisions: int
    deadlocks: int
    waiting_s_per_move: float = 0.0
    moves: int = 0
    tracks: list[list[int]] = field(default_factory=list, repr=False)


@dataclass
class _Job:
    qc: int
    loading: bool
    bay: int  # index into the bay list
    agent: int = -1
    stage: int = 0  # 0 going to the first errand, 1 going to the second


class _Terminal:
    """State of one run."""

    def __init__(self, layout: TerminalLayout, n: int, o: TerminalOptions, rng: np.random.Generator):
        g = layout.grid
        self.w = g.width
        self.o, self.rng, self.n = o, rng, n
        self.nbr = neighbour_table(~g.blocked)
        self.tables = DistanceTables(self.nbr)
        cell = lambda xy: xy[1] * self.w + xy[0]  # noqa: E731
        self.qc = [cell(p) for p in layout.qc_points]
        self.bays = [cell(p) for pts in layout.block_points for p in pts]
        self.bay_block = [b for b, pts in enumerate(layout.block_points) for _ in pts]
        self.depots = [cell(p) for p in layout.depots[:n]]
        y0 = layout.rows["yard"][0]
        self.pocket = np.zeros(self.nbr.shape[0], dtype=bool)  # dead-end bays of the blocks
        self.pocket[y0 * self.w:] = True
        r0, r1 = layout.rows["driving"]
        self.lanes = [y * self.w + x for y in range(r0, r1 + 1) for x in range(1, self.w - 1)
                      if not g.blocked[y, x]]
        m = o.manned
        self.pos = np.array(self.depots + list(rng.choice(self.lanes, size=m, replace=False)),
                            dtype=np.int32)
        self.manned_goal = [int(rng.choice(self.lanes)) for _ in range(m)]
        self.jobs: list[_Job] = []
        self.job_of = [-1] * n
        self.qc_ready = [o.qc_restore_s + o.qc_move_s] * len(self.qc)  # next handover possible
        self.qc_wait = [0] * len(self.qc)
        self.yc_free = [0] * len(layout.block_points)
        self.service_until = np.zeros(n, dtype=np.int64)
        self.moves = 0
        self.busy = 0
        self.waiting = 0
        self.delayed_s = 0
        self.still = np.zeros(n, dtype=np.int64)
        self.deadlocked: set[int] = set()
        self.prio = rng.random(n + m)
        self.delays = DelayModel(DelayConfig(minDelay=o.delay_min_s, maxDelay=o.delay_max_s,
                                             pDelay=o.p_delay), n, rng)
        for q in range(len(self.qc)):
            for _ in range(o.lookahead):
                self._new_job(q)

    def _new_job(self, q: int) -> None:
        self.jobs.append(_Job(q, bool(self.rng.random() < self.o.loading_share),
                              int(self.rng.integers(len(self.bays)))))

    def _errand(self, j: _Job) -> int:
        first, second = (self.bays[j.bay], self.qc[j.qc]) if j.loading else (self.qc[j.qc], self.bays[j.bay])
        return first if j.stage == 0 else second

    def assign(self) -> None:
        free = [a for a in range(self.n) if self.job_of[a] < 0]
        open_jobs = [k for k, j in enumerate(self.jobs) if j.agent == -1]
        if not free or not open_jobs:
            return
        firsts = [self._errand(self.jobs[k]) for k in open_jobs]
        got = assign_tasks("matching", self.tables, free, self.pos, open_jobs, firsts,
                           np.zeros(len(open_jobs)))
        for a, k in got.items():
            self.job_of[a] = k
            self.jobs[k].agent = a

    def _serve(self, a: int, t: int) -> None:
        """Agent ``a`` stands on its errand at step ``t``: hand over when the crane is ready."""
        k = self.job_of[a]
        j = self.jobs[k]
        at_qc = (j.stage == 0) != j.loading
        if at_qc:
            if t < self.qc_ready[j.qc]:
                self.waiting += 1
                return
            self.qc_wait[j.qc] += t - self.qc_ready[j.qc]
            self.qc_ready[j.qc] = t + self.o.qc_restore_s + self.o.qc_move_s
            self.moves += 1
            self.service_until[a] = t + 1
            self._new_job(j.qc)
        else:
            b = self.bay_block[j.bay]
            start = max(t, self.yc_free[b])
            self.waiting += start - t
            self.yc_free[b] = start + self.o.yc_s
            self.service_until[a] = start + self.o.yc_s
        j.stage += 1
        if j.stage == 2:
            self.job_of[a] = -1
            self.jobs[k] = _Job(-1, False, -1, agent=-2)  # finished: a placeholder keeps ids
            self.assign()

    def step(self, t: int) -> None:
        n, m = self.n, self.o.manned
        goals = np.empty(n + m, dtype=np.int64)
        for a in range(n):
            k = self.job_of[a]
            goals[a] = self._errand(self.jobs[k]) if k >= 0 else self.depots[a]
        for v in range(m):
            if self.pos[n + v] == self.manned_goal[v]:
                self.manned_goal[v] = int(self.rng.choice(self.lanes))
            goals[n + v] = self.manned_goal[v]
        fixed = np.zeros(n + m, dtype=bool)
        delayed = self.delays.step()
        self.delayed_s += int(delayed.sum())
        fixed[:n] = delayed | (self.service_until > t)
        has_job = np.array([k >= 0 for k in self.job_of])
        self.busy += int(has_job.sum())
        self.prio[:n] += has_job
        pr = self.prio.copy()
        pr[n:] += 1e9  # manned vehicles first: AGVs give way
        leaving = self.pocket[self.pos[:n]] & (goals[:n] != self.pos[:n])
        pr[:n][leaving] += 1e6  # out of a dead-end bay before anyone goes in
        order = np.argsort(-pr, kind="stable").astype(np.int32)
        slot = self.tables.slots(goals)
        occ = np.full(self.nbr.shape[0], -1, dtype=np.int32)
        nxt = np.empty(n + m, dtype=np.int32)
        pibt_step(self.nbr, self.tables.table, slot, self.pos, np.zeros(n + m, dtype=np.int32),
                  order, fixed, self.rng.integers(0, 1 << 30, size=n + m), False, occ, occ.copy(), nxt)
        moved = nxt[:n] != self.pos[:n]
        self.pos = nxt
        self.still = np.where(moved | ~has_job | fixed[:n], 0, self.still + 1)
        for a in range(n):
            k = self.job_of[a]
            if k >= 0 and self.service_until[a] <= t + 1 and self.pos[a] == self._errand(self.jobs[k]):
                self._serve(a, t + 1)
                self.still[a] = 0
            elif k >= 0 and self.still[a] >= self.o.stuck_s and not fixed[a]:
                self.deadlocked.add(a)


def count_collisions(tracks: list[list[int]]) -> int:
    """Vertex and swap conflicts between the tracks (cells per step), counted independently."""
    arr = np.asarray(tracks)
    bad = 0
    for t in range(arr.shape[1]):
        col = arr[:, t]
        bad += col.size - np.unique(col).size
        if t:
            prev = arr[:, t - 1]
            moving = {(int(a), int(b)) for a, b in zip(prev, col, strict=True) if a != b}
            bad += sum(1 for a, b in moving if (b, a) in moving) // 2
    return bad


def run_terminal(opts: TerminalOptions, agvs: int, seed: int, keep_tracks: bool = False,
                 steps: int | None = None) -> TerminalRow:
    """One lifelong terminal run of ``opts.hours`` (or ``steps`` seconds)."""
    rng = np.random.default_rng(seed)
    layout = make_terminal(opts.cranes, opts.blocks, buffer_lanes=3, connectivity=4)
    sim = _Terminal(layout, agvs, opts, rng)
    sim.assign()
    T = steps if steps is not None else int(round(opts.hours * 3600))
    tracks = [[int(c)] for c in sim.pos.tolist()]
    for t in range(T):
        sim.step(t)
        for a, c in enumerate(sim.pos.tolist()):
            tracks[a].append(c)
    hours = T / 3600.0
    q = len(sim.qc)
    row = TerminalRow(
        agvs=agvs, seed=seed,
        moves_per_qc_hour=round(sim.moves / (q * hours), 3),
        utilisation=round(sim.busy / (agvs * T), 4),
        delay_cost=round(sum(sim.qc_wait) / (q * hours), 1),
        collisions=count_collisions(tracks),
        deadlocks=len(sim.deadlocked),
        waiting_s_per_move=round(sim.waiting / max(1, sim.moves), 1),
        moves=sim.moves,
    )
    if keep_tracks:
        row.tracks = tracks
    return row


def sweep(opts: TerminalOptions, sizes: list[int], seeds: int,
          progress: Callable[[str], None] | None = None, csv_path: Path | None = None) -> list[TerminalRow]:
    """Every fleet size times seeds ``0 .. seeds - 1``; rows written to ``csv_path`` as they come."""
    rows: list[TerminalRow] = []
    for n in sizes:
        for s in range(seeds):
            rows.append(run_terminal(opts, n, s))
            if csv_path is not None:
                write_throughput_csv(rows, csv_path)
            if progress is not None:
                r = rows[-1]
                progress(f"{n} AGVs seed {s}: {r.moves_per_qc_hour} moves/QC/h")
    return rows


def write_throughput_csv(rows: list[TerminalRow], path: Path) -> None:
    """``throughput.csv``: one row per fleet size and seed, written atomically."""
    from agvplan.io.atomic import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            d = asdict(r)
            w.writerow([d[c] for c in CSV_COLUMNS])
