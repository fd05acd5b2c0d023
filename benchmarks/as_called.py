"""What the tick benchmarks share (bench_tick.py, bench_replay.py): their options, a robot's virtual
bus in its own process with busy processes beside it, and ticks called as the scheduler calls them,
in rotation, one per period after a sleep, each timed with this thread's CPU clock
(time.thread_time: other processes do not count; their cache traffic does)."""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import time
from typing import Callable, Iterator

import numpy as np


def options(doc: str | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=doc.splitlines()[0] if doc else None)
    ap.add_argument("--ticks", type=int, default=3000, help="ticks of each path")
    ap.add_argument("--rate", type=float, default=600.0)
    ap.add_argument("--load", type=int, default=0, help="busy background processes during the run")
    return ap.parse_args()


@contextlib.contextmanager
def external_bus(robot: str, load: int) -> Iterator[str]:
    """The port of `gaitrun virtual-bus ROBOT` in its own process, with ``load`` busy processes."""
    server = subprocess.Popen([sys.executable, "-m", "gaitrun", "virtual-bus", robot],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(load)]
    try:
        yield server.stdout.readline().split(":", 1)[1].strip()
    finally:
        for p in busy:
            p.kill()
        server.terminate()
        server.wait()


@contextlib.contextmanager
def closed(log) -> Iterator[None]:
    """A benchmark's run log (RunLog), closed whatever happens."""
    try:
        yield
    finally:
        log.close("benchmark")


def in_rotation(paths: dict[str, Callable[[float], None]], ticks: int, rate: float,
                time_of: Callable[[float], float] = lambda t: t,
                slack: Callable[[str], None] | None = None) -> dict[str, list[float]]:
    """Each path called ``ticks`` times, one path per period in turn, after a sleep of one period;
    the argument is ``time_of`` the seconds since the start. Returns each call's CPU seconds.
    ``slack(name)``, if given, runs after each call, untimed here (the slack before the next tick)."""
    cpu: dict[str, list[float]] = {name: [] for name in paths}
    clock, period, t0 = time.thread_time, 1.0 / rate, time.monotonic()
    for _ in range(ticks):
        for name, fn in paths.items():
            time.sleep(period)
            c0 = clock()
            fn(time_of(time.monotonic() - t0))
            cpu[name].append(clock() - c0)
            if slack is not None:
                slack(name)
    return cpu


def print_as_called(what: str, cpu: dict[str, list[float]], rate: float, load: int) -> dict[str, float]:
    """The heading and a p50 / p99 line per path (µs of CPU); returns the p50s."""
    ticks = len(next(iter(cpu.values())))
    print(f"{what}, {ticks} ticks of each path, in rotation, one per {1e3 / rate:.2f} ms; {load} busy processes; "
          f"load average {os.getloadavg()[0]:.2f}")
    width = max(map(len, cpu)) + 2
    print(f"{'path':<{width}} {'as called p50':>14} {'p99':>8}  (µs of CPU)")
    p50 = {}
    for name, v in cpu.items():
        p50[name] = float(np.percentile(v, 50)) * 1e6
        print(f"{name:<{width}} {p50[name]:>14.1f} {np.percentile(v, 99) * 1e6:>8.1f}")
    return p50
