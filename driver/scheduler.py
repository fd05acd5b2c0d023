"""Fixed-rate open-loop tick scheduling on absolute deadlines of a monotonic clock.

Tick k is due at ``t0 + k / rate``; a late tick is sent late (its phase comes from the time
it is actually sent, so lateness never shifts the gait) and a tick whose successor is already
due is skipped and counted as an overrun, so delays never accumulate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass
class TickStats:
    """Lateness of every tick sent (seconds after its deadline) and the ticks skipped."""

    lateness: list[float] = field(default_factory=list)
    overruns: int = 0

    @property
    def count(self) -> int:
        return len(self.lateness)

    def summary(self) -> dict:
        late = np.asarray(self.lateness) * 1e3
        pct = (lambda q: float(np.percentile(late, q))) if late.size else (lambda q: 0.0)
        return {"count": self.count, "overruns": self.overruns, "lateness_ms_p50": pct(50),
                "lateness_ms_p99": pct(99), "lateness_ms_max": float(late.max()) if late.size else 0.0}


class StopStreaming(Exception):
    """Raised by a tick callback (or a stop check) to end the current stage early."""


class Scheduler:
    """Calls ``tick(t_send)`` at ``rate_hz`` until ``duration_s`` has elapsed from ``start``.

    ``t_send`` is the clock reading just before the tick's work, relative to ``start``; the
    callback derives the gait phase from it. ``idle(budget_s)`` is offered the slack before
    the next deadline (readback, health polling) and must return within the budget.
    """

    def __init__(self, rate_hz: float, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        if not rate_hz > 0:
            raise ValueError(f"tick rate must be positive, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.period = 1.0 / self.rate_hz
        self.clock = clock
        self.sleep = sleep
        self.stats = TickStats()

    def run(self, duration_s: float, tick: Callable[[float], None], *, start: float | None = None,
            idle: Callable[[float], None] | None = None,
            should_stop: Callable[[], bool] = lambda: False) -> float:
        """Stream ticks at k/rate for k = 0 .. floor(duration * rate), so a stage ends on its
        final pose; returns the start time used so consecutive stages can share a clock."""
        t0 = self.clock() if start is None else start
        last = math.floor(duration_s * self.rate_hz + 1e-9)
        k = 0
        while k <= last:
            if should_stop():
                raise StopStreaming
            deadline = t0 + k * self.period
            now = self.clock()
            if now < deadline:
                self.sleep(deadline - now)
                now = self.clock()
            behind = int((now - t0) * self.rate_hz + 1e-9) - k  # ticks already due after this one
            if behind > 0 and k + behind <= last:
                self.stats.overruns += behind  # skip them: send the newest due tick now
                k += behind
                deadline = t0 + k * self.period
            self.stats.lateness.append(now - deadline)
            tick(now - t0)
            k += 1
            if idle is not None and k <= last:
                budget = t0 + k * self.period - self.clock()
                if budget > 0:
                    idle(budget)
        return t0
