"""Cost of one pose of the gait: the formulas against the per-cycle table, in a hot loop and
called once per period after a sleep.

The hot loop calls the same function back to back (timeit). "As called" is one call per period
after a sleep (600 Hz here), measured with this thread's CPU clock, so other processes on the
machine do not count (their cache traffic does: that is the point). `Gait.pose` evaluates the
formulas (eqs. 2-4); `CycleTable.setpoint` interpolates the per-cycle table and computes contacts
exactly (angles, ticks and contacts). Both are measured in alternation in the same run.

The runner's gait tick no longer computes a pose: it sends a goal write precomputed from the
table's pieces (`CycleTable.tick_pieces`), and its ticks.csv rows come from
`CycleTable.setpoints` in the slack; `bench_tick.py` measures that tick as the scheduler calls it.

Run: python benchmarks/bench_gait.py [--calls 3000] [--rate 600]
"""

from __future__ import annotations

import argparse
import os
import time
import timeit

import numpy as np

from gaitrun.gaits import make_gait
from gaitrun.robots import load_robot


def per_call_us(fn, number: int = 20000, repeat: int = 5) -> float:
    times = np.array(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6
    return float(np.median(times))


def as_called_us(fns: dict, calls: int, rate: float) -> dict[str, tuple[float, float]]:
    """p50/p99 CPU µs of each function called once per period after a sleep, in alternation."""
    cpu = {k: [] for k in fns}
    names = list(fns)
    rng = np.random.default_rng(1)
    clock = time.thread_time
    for n in range(calls * len(names)):
        name = names[n % len(names)]
        phase = float(rng.uniform(0, 2 * np.pi))
        time.sleep(1.0 / rate)
        c0 = clock()
        fns[name](phase)
        cpu[name].append(clock() - c0)
    return {k: (float(np.percentile(v, 50)) * 1e6, float(np.percentile(v, 99)) * 1e6) for k, v in cpu.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=3000)
    ap.add_argument("--rate", type=float, default=600.0)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; as called: one call per {1e3 / args.rate:.2f} ms period, "
          f"{args.calls} calls each, CPU time of this thread")
    print(f"{'robot':<11} {'joints':>6} {'pose hot':>9} {'table hot':>10} {'pose as called p50/p99':>24} "
          f"{'table as called p50/p99':>25} {'ratio p50':>9}")
    for name in ("quadruped", "hexapod", "myriapod", "sidewinder"):
        robot = load_robot(name)
        gait = make_gait(robot)
        table = gait.cycle_table()
        phases = iter(np.random.default_rng(0).uniform(0, 2 * np.pi, 10**7))
        hot_pose = per_call_us(lambda gait=gait, phases=phases: gait.pose(next(phases)))
        hot_table = per_call_us(lambda table=table, phases=phases: table.setpoint(next(phases)))
        called = as_called_us({"pose": gait.pose, "table": table.setpoint}, args.calls, args.rate)
        (p50, p99), (t50, t99) = called["pose"], called["table"]
        print(f"{name:<11} {len(robot.joints):>6} {hot_pose:>7.1f}µs {hot_table:>8.1f}µs {p50:>13.1f} / {p99:<8.1f} "
              f"{t50:>14.1f} / {t99:<8.1f} {p50 / t50:>8.1f}x")
    g = make_gait(load_robot("myriapod"))
    t = g.cycle_table()
    print(f"myriapod table: {t.phases} phases, largest error at the cells' midpoints {t.max_error_deg:.1e} deg")
    batch = np.linspace(0, 2 * np.pi, 10000)
    med = per_call_us(lambda: g.ticks(batch), number=20)
    print(f"myriapod, 10 000 phases in one call of Gait.ticks: {med / 1e3:.2f} ms ({med / 10000 * 1e3:.0f} ns per tick)")


if __name__ == "__main__":
    main()
