"""Random delays of agents as LoRR models them (Start-Kit ``DelayGenerator``).

Each step, every agent not already delayed may start a delay: independently with probability
``p`` (``bernoulli``), or a Poisson number with mean ``n * p`` of them chosen at random
(``poisson``). A delay lasts a ``uniform`` integer in ``[min, max]`` steps or a ``gaussian`` one
(mean ``min + mean_ratio * (max - min)``, deviation ``std_ratio * (max - min)``, rounded and
clipped to ``[min, max]``). A delayed agent can only wait.
"""

from __future__ import annotations

import numpy as np

from agvplan.errors import InputError
from agvplan.lifelong.problem import DelayConfig

__all__ = ["DelayModel"]


class DelayModel:
    """Draws the delays of ``n`` agents step by step from one seeded generator."""

    def __init__(self, cfg: DelayConfig, n: int, rng: np.random.Generator) -> None:
        if cfg.eventModel not in ("bernoulli", "poisson"):
            raise InputError(f"delay event model must be bernoulli or poisson, got {cfg.eventModel!r}")
        if cfg.durationModel not in ("uniform", "gaussian"):
            raise InputError(f"delay duration model must be uniform or gaussian, got {cfg.durationModel!r}")
        if cfg.minDelay < 0 or cfg.maxDelay < cfg.minDelay or not 0.0 <= cfg.pDelay <= 1.0:
            raise InputError("delays need 0 <= min <= max and 0 <= p <= 1")
        self.cfg = cfg
        self.n = n
        self.rng = rng
        self.remaining = np.zeros(n, dtype=np.int64)
        self.intervals: list[list[list[int]]] = [[] for _ in range(n)]
        self.t = 0

    def _duration(self, k: int) -> np.ndarray:
        c = self.cfg
        if c.minDelay == c.maxDelay:
            return np.full(k, c.minDelay, dtype=np.int64)
        if c.durationModel == "uniform":
            return self.rng.integers(c.minDelay, c.maxDelay + 1, size=k)
        span = c.maxDelay - c.minDelay
        draw = self.rng.normal(c.minDelay + span * c.gaussMeanRatio, span * c.gaussStdRatio, size=k)
        return np.clip(np.rint(draw), c.minDelay, c.maxDelay).astype(np.int64)

    def step(self) -> np.ndarray:
        """Advance one step; returns the boolean mask of agents delayed during it."""
        self.remaining[self.remaining > 0] -= 1
        free = np.flatnonzero(self.remaining == 0)
        if self.cfg.pDelay > 0 and free.size:
            if self.cfg.eventModel == "bernoulli":
                chosen = free[self.rng.random(free.size) < self.cfg.pDelay]
            else:
                k = min(int(self.rng.poisson(self.n * self.cfg.pDelay)), free.size)
                chosen = self.rng.choice(free, size=k, replace=False) if k else free[:0]
            if chosen.size:
                dur = self._duration(chosen.size)
                self.remaining[chosen] = dur
                for a, d in zip(chosen.tolist(), dur.tolist(), strict=True):
                    if d > 0:
                        self.intervals[a].append([self.t, self.t + d])
        self.t += 1
        return self.remaining > 0
